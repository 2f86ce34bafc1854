# ustir::core — the DEM engine and the analyses. Eigen, the standard library
# and threads only: no gRPC, no protobuf, no SQLite (tests/arch checks).
file(GLOB_RECURSE USTIR_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(ustir_core ${USTIR_CORE_SOURCES})
add_library(ustir::core ALIAS ustir_core)
# Headers are included as "core/<sub>/<file>.h" from the repository root.
target_include_directories(ustir_core PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(ustir_core
  PUBLIC Eigen3::Eigen Threads::Threads ustir::sanitizers
  PRIVATE ustir::warnings)
target_compile_features(ustir_core PUBLIC cxx_std_20)
