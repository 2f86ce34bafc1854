ustir_add_test(ustir_storage_tests
  SOURCES job_store_test.cc sqlite_test.cc housekeeping_test.cc
  LIBS ustir::storage SQLite::SQLite3
  LABELS unit)
