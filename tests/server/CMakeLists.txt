# Unit: the job manager's state machine (against a test double of the engine)
# and the proto <-> core translation.
ustir_add_test(ustir_server_tests
  SOURCES job_manager_test.cc translate_test.cc
  LIBS ustir::server
  LABELS unit)
