# ustir-client: a thin CLI over the ustir.v1 API. Depends on proto + gRPC
# only, never on the core: --svg/--png export asks ustird to draw the plot
# (RenderSeparationPlot) and writes the bytes it gets.
add_library(ustir_client_lib STATIC client.cc study.cc study_options.cc submit_options.cc)
target_include_directories(ustir_client_lib PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ustir_client_lib
  PUBLIC ustir::proto gRPC::grpc++ CLI11::CLI11
  PRIVATE ustir::warnings ustir::sanitizers)

add_executable(ustir-client main.cc)
target_link_libraries(ustir-client
  PRIVATE ustir_client_lib CLI11::CLI11 ustir::warnings ustir::sanitizers)
install(TARGETS ustir-client RUNTIME DESTINATION bin)
