# Unit: the job manager's state machine (against a test double of the engine)
# and the proto <-> core translation.
ustir_add_test(ustir_server_tests
  SOURCES job_manager_test.cc translate_test.cc service_impl_test.cc admission_test.cc
    hardening_test.cc
  LIBS ustir::server
  LABELS unit)

# End to end: the real ustird (real engine) and ustir-client binaries.
# e2e_property_test.cc also links ustir::server: it checks each live answer
# against admitJob's for the same limits.
ustir_add_test(ustir_e2e_tests
  SOURCES e2e_test.cc e2e_hardening_test.cc e2e_property_test.cc e2e_study_test.cc
    e2e_worker_test.cc
  LIBS ustir::proto ustir::server gRPC::grpc++
  LABELS e2e)
target_include_directories(ustir_e2e_tests PRIVATE ${PROJECT_SOURCE_DIR})
target_compile_definitions(ustir_e2e_tests PRIVATE
  USTIRD_PATH="$<TARGET_FILE:ustird>"
  USTIR_CLIENT_PATH="$<TARGET_FILE:ustir-client>"
  USTIR_WORKER_PATH="$<TARGET_FILE:ustir-worker>")
add_dependencies(ustir_e2e_tests ustird ustir-client ustir-worker)
# The engine built without optimisation (Debug) runs these tiny jobs ~100x
# slower (minutes each): there the suite skips itself with a note unless
# USTIR_E2E_FORCE=1. Run the e2e label from a Release or RelWithDebInfo build.
target_compile_definitions(ustir_e2e_tests PRIVATE
  $<$<CONFIG:Debug>:USTIR_E2E_UNOPTIMIZED_ENGINE>)
