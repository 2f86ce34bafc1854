cmake_minimum_required(VERSION 3.25)
project(ustir VERSION 0.1.0 LANGUAGES CXX)

# ---------------------------------------------------------------------------
# Options
# ---------------------------------------------------------------------------
option(USTIR_WERROR "Treat compiler warnings as errors" OFF)
option(USTIR_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(USTIR_BUILD_TESTS "Build the GoogleTest suite" ON)
option(USTIR_BUILD_BENCH "Build the benchmarks under bench/" ON)
option(USTIR_BUILD_SERVICE "Build the gRPC daemon, client and SQLite storage" ON)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Dependencies)   # every find_package lives there
include(Warnings)       # ustir_warnings interface target

# ---------------------------------------------------------------------------
# Targets (one-way dependencies: see README "Architecture")
# ---------------------------------------------------------------------------
add_subdirectory(core)
foreach(dir plot storage proto server worker client)
  if(USTIR_BUILD_SERVICE OR dir STREQUAL "plot")
    if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
      add_subdirectory(${dir})
    endif()
  endif()
endforeach()

if(USTIR_BUILD_BENCH)
  add_subdirectory(bench)
endif()

if(USTIR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

# After enable_testing(): their tests (Python's unittest) are registered here.
if(USTIR_BUILD_SERVICE)
  add_subdirectory(clients/python)
  add_subdirectory(web)
endif()
