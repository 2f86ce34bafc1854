# Benchmarks: speed-vs-error programs, not tests. Each .cc here is one program;
# cli.h holds their shared command-line conventions.
file(GLOB USTIR_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
foreach(src ${USTIR_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ustir::core CLI11::CLI11 ustir::warnings)
endforeach()

# mixing_study and speed_vs_error draw their pictures when the Cairo plots are built.
foreach(name mixing_study speed_vs_error)
  if(TARGET ${name} AND TARGET ustir_plot)
    target_link_libraries(${name} PRIVATE ustir::plot)
    target_compile_definitions(${name} PRIVATE USTIR_HAVE_PLOT=1)
  endif()
endforeach()
