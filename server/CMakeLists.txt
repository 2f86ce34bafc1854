# ustird: the gRPC job daemon. ustir_server is everything but main(), so the
# tests can drive the job manager and the impl functions directly.
add_library(ustir_server STATIC
  event_log.cc
  job_manager.cc
  translate.cc
  service_impl.cc
  service.cc)
add_library(ustir::server ALIAS ustir_server)
target_include_directories(ustir_server PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ustir_server
  PUBLIC ustir::core ustir::storage ustir::proto gRPC::grpc++
  PRIVATE ustir::warnings ustir::sanitizers)

add_executable(ustird main.cc)
target_link_libraries(ustird
  PRIVATE ustir::server gRPC::grpc++_reflection CLI11::CLI11 ustir::warnings ustir::sanitizers)
install(TARGETS ustird RUNTIME DESTINATION bin)
