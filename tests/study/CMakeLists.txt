# Study layer. study_tests (unit): spec validation, the tank
# walls, the pour lattice; no time stepping. study_physics_tests (physics,
# slow): the fill, stirring runs, checkpoint/restore, cancel, on a 400-sphere
# short tank at rayleigh_fraction 0.3 (small_scene.h), about a minute on 2
# cores in Release. Most start from one settled bed, which the fixture
# test study.small_bed settles once and hands them in a file (without it,
# each test process would settle its own).
ustir_add_test(study_tests
  SOURCES
    mixing_spec_test.cc
    tank_test.cc
    pour_test.cc
  LIBS ustir::core
  LABELS unit)

set(USTIR_SMALL_BED ${CMAKE_CURRENT_BINARY_DIR}/small_bed.bin)
add_executable(small_bed small_bed_main.cc small_scene.cc)
target_link_libraries(small_bed PRIVATE ustir::core ustir::warnings ustir::sanitizers)
add_test(NAME study.small_bed COMMAND small_bed ${USTIR_SMALL_BED})
set_tests_properties(study.small_bed PROPERTIES LABELS slow FIXTURES_SETUP small_bed)

ustir_add_test(study_physics_tests
  SOURCES
    small_scene.cc
    fill_test.cc
    mixing_run_test.cc
  LIBS ustir::core
  LABELS slow
  PROPERTIES FIXTURES_REQUIRED small_bed ENVIRONMENT USTIR_SMALL_BED=${USTIR_SMALL_BED})
