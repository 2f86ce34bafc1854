# Benchmarks: speed-vs-error programs, not tests. Each .cc here is one program.
file(GLOB USTIR_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
foreach(src ${USTIR_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ustir::core ustir::warnings)
endforeach()

# mixing_study draws Fig. 9 (S(N) with the fits) when the Cairo plots are built.
if(TARGET mixing_study AND TARGET ustir_plot)
  target_link_libraries(mixing_study PRIVATE ustir::plot)
  target_compile_definitions(mixing_study PRIVATE USTIR_HAVE_PLOT=1)
endif()
