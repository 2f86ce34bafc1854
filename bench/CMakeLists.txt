# Benchmarks: speed-vs-error programs, not tests. Each .cc here is one program.
file(GLOB USTIR_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
foreach(src ${USTIR_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE ustir::core ustir::warnings)
endforeach()
