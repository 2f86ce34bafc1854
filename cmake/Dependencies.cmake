# All external dependencies are found here, once, from Debian 12 packages
# (installed by deploy/setup.sh). No network fetches at build time.
find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED CONFIG)

if(USTIR_BUILD_SERVICE)
  find_package(Protobuf REQUIRED)           # module mode on Debian 12
  find_package(gRPC REQUIRED CONFIG)
  find_package(SQLite3 REQUIRED)
  find_program(USTIR_GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)
endif()

find_package(PkgConfig REQUIRED)
pkg_check_modules(CAIRO REQUIRED IMPORTED_TARGET cairo)
# fontconfig (pulled in by cairo) is linked by ustir::plot directly, to free
# its process-wide caches for leak checkers (plot/plot.h releaseProcessCaches).
pkg_check_modules(FONTCONFIG REQUIRED IMPORTED_TARGET fontconfig)

# Command lines: ustird, ustir-client and the programs under bench/.
if(USTIR_BUILD_SERVICE OR USTIR_BUILD_BENCH)
  find_package(CLI11 REQUIRED CONFIG)
endif()

if(USTIR_BUILD_TESTS)
  find_package(GTest REQUIRED)
endif()
