include(GoogleTest)

# Shared test main: floating-point traps on (divide-by-zero, invalid,
# overflow), so a NaN born in the engine fails the test where it is born.
add_library(ustir_test_main STATIC test_main.cc)
target_link_libraries(ustir_test_main PUBLIC GTest::gtest GTest::gmock PRIVATE ustir::warnings)

# ustir_add_test(NAME SOURCES a.cc b.cc LIBS x y LABELS physics [PROPERTIES k v ...])
# Labels: unit (fast, no time stepping to speak of), physics (DEM
# verification, seconds), slow (long settling runs: Release only), e2e (a
# real ustird).
function(ustir_add_test name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS;LABELS;PROPERTIES" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE ustir_test_main ${T_LIBS} ustir::warnings ustir::sanitizers)
  # One label per test binary: gtest_discover_tests passes its PROPERTIES
  # through a script that splits a list, so "physics;slow" would lose "slow".
  list(LENGTH T_LABELS n_labels)
  if(NOT n_labels EQUAL 1)
    message(FATAL_ERROR "ustir_add_test(${name}): give exactly one label (unit, physics, slow, e2e)")
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS ${T_LABELS} ${T_PROPERTIES} DISCOVERY_TIMEOUT 60)
endfunction()

set(USTIR_TEST_DIRS arch core physics analysis plot study)
if(USTIR_BUILD_SERVICE)
  list(APPEND USTIR_TEST_DIRS storage server client slurm deploy)
endif()
foreach(dir ${USTIR_TEST_DIRS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
