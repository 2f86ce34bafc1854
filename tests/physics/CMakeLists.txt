ustir_add_test(physics_tests
  SOURCES hertz_impact_test.cc friction_test.cc rotation_test.cc
  LIBS ustir::core
  LABELS physics)
target_include_directories(physics_tests PRIVATE ${PROJECT_SOURCE_DIR})
