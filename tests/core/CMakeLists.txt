ustir_add_test(core_tests
  SOURCES ellipsoid_geometry_test.cc walls_test.cc scene_test.cc
  LIBS ustir::core
  LABELS unit)
