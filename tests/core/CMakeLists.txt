ustir_add_test(core_tests
  SOURCES ellipsoid_geometry_test.cc walls_test.cc scene_test.cc executor_test.cc rigid_test.cc
    contact_law_lanes_test.cc neighbor_test.cc
  LIBS ustir::core
  LABELS unit)
target_include_directories(core_tests PRIVATE ${PROJECT_SOURCE_DIR})

# 10,000 pairs against brute force: 12 s in Release, minutes under ASan.
ustir_add_test(core_slow_tests
  SOURCES ellipsoid_brute_force_test.cc
  LIBS ustir::core
  LABELS slow)
target_include_directories(core_slow_tests PRIVATE ${PROJECT_SOURCE_DIR})
