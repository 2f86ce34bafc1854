# ustird: the gRPC job daemon. ustir_server is everything but main(), so the
# tests can drive the job manager and the impl functions directly. ustir::plot
# draws the pictures the client asks for (RenderSeparationPlot), so that the
# client needs no plotting library.
add_library(ustir_server STATIC
  admission.cc
  db_lock.cc
  event_log.cc
  job_manager.cc
  job_runner.cc
  translate.cc
  service_impl.cc
  worker_wire.cc
  remote_channel.cc
  service.cc)
add_library(ustir::server ALIAS ustir_server)
target_include_directories(ustir_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ustir_server
  PUBLIC ustir::core ustir::storage ustir::proto ustir::plot gRPC::grpc++
  PRIVATE ustir::warnings ustir::sanitizers)

add_executable(ustird main.cc)
target_link_libraries(ustird
  PRIVATE ustir::server ustir::plot gRPC::grpc++_reflection CLI11::CLI11 ustir::warnings ustir::sanitizers)
install(TARGETS ustird RUNTIME DESTINATION bin)
