# ustir::plot — Cairo pictures (SVG, PNG) of the mixing analyses. Uses
# ustir::core for the plain analysis structs; core itself never sees Cairo.
# fontconfig (a dependency of Debian's cairo) is linked directly only for
# releaseProcessCaches(), which frees its caches for leak checkers.
add_library(ustir_plot
  canvas.cc
  cost_error.cc
  separation_curve.cc
  spread.cc
  tank_plots.cc)
add_library(ustir::plot ALIAS ustir_plot)
target_include_directories(ustir_plot PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ustir_plot
  PUBLIC ustir::core
  PRIVATE PkgConfig::CAIRO PkgConfig::FONTCONFIG ustir::warnings)
