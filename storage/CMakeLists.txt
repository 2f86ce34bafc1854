# ustir::storage — SQLite: schema migrations, jobs, samples, checkpoints, fits
# and recordings. Plain record structs only: no protobuf, no core headers.
add_library(ustir_storage sqlite.cc job_store.cc)
add_library(ustir::storage ALIAS ustir_storage)
target_include_directories(ustir_storage PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ustir_storage
  PUBLIC SQLite::SQLite3
  PRIVATE ustir::warnings ustir::sanitizers)
target_compile_features(ustir_storage PUBLIC cxx_std_20)
