ustir_add_test(physics_tests
  SOURCES hertz_impact_test.cc friction_test.cc rotation_test.cc conservation_test.cc
    candidates_test.cc
    hard_cases_test.cc rolling_friction_test.cc guard_recovery_test.cc window_impulse_test.cc
  LIBS ustir::core
  LABELS physics)
target_include_directories(physics_tests PRIVATE ${PROJECT_SOURCE_DIR})

# Long settling runs: Release builds only (see .ci/run).
ustir_add_test(physics_slow_tests
  SOURCES rest_test.cc
  LIBS ustir::core
  LABELS slow)
target_include_directories(physics_slow_tests PRIVATE ${PROJECT_SOURCE_DIR})
