ustir_add_test(ustir_analysis_tests
  SOURCES
    separation_index_test.cc
    exponential_fit_test.cc
    velocity_field_test.cc
    vtk_writer_test.cc
    cross_section_test.cc
    trajectory_test.cc
    bed_surface_test.cc
  LIBS ustir::core
  LABELS unit)
