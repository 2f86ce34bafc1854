# Study layer (issue 4). study_tests (unit): spec validation, the tank
# walls, the pour lattice; no time stepping. study_physics_tests (physics,
# slow): the fill, stirring runs, checkpoint/restore, cancel, on a 400-sphere
# short tank at rayleigh_fraction 0.3 (small_scene.h), about a minute on 2
# cores in Release.
ustir_add_test(study_tests
  SOURCES
    mixing_spec_test.cc
    tank_test.cc
    pour_test.cc
  LIBS ustir::core
  LABELS unit)

ustir_add_test(study_physics_tests
  SOURCES
    small_scene.cc
    fill_test.cc
    mixing_run_test.cc
  LIBS ustir::core
  LABELS slow)
