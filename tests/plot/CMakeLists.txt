ustir_add_test(ustir_plot_tests
  SOURCES plot_test.cc
  LIBS ustir::plot ustir::core
  LABELS unit)
