# Unit: what `ustir-client submit` claims about the defaults (its --help)
# against core::MixingSpec{}. The client may not include the core; this test
# links both to compare them.
ustir_add_test(ustir_client_tests
  SOURCES submit_defaults_test.cc
  LIBS ustir_client_lib ustir::core
  LABELS unit)
