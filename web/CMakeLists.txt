# ustir-web: the live page, a gRPC client of ustird serving HTTP
# (cpp-httplib from Debian's libcpp-httplib-dev, which ships it compiled).
# Like the client it speaks the API only, never the core.
find_path(USTIR_HTTPLIB_INCLUDE httplib.h)
find_library(USTIR_HTTPLIB_LIB cpp-httplib)
if(NOT USTIR_HTTPLIB_INCLUDE OR NOT USTIR_HTTPLIB_LIB)
  message(STATUS "httplib.h not found (libcpp-httplib-dev): ustir-web is not built")
  return()
endif()
add_executable(ustir-web main.cc)
target_include_directories(ustir-web PRIVATE ${PROJECT_SOURCE_DIR} ${USTIR_HTTPLIB_INCLUDE})
target_link_libraries(ustir-web
  PRIVATE ustir::proto gRPC::grpc++ CLI11::CLI11 ${USTIR_HTTPLIB_LIB} ustir::warnings
          ustir::sanitizers)
install(TARGETS ustir-web RUNTIME DESTINATION bin)

if(USTIR_BUILD_TESTS)
  include(PythonTest)
  ustir_add_python_test(web.page ${CMAKE_CURRENT_SOURCE_DIR}
    ENVIRONMENT "USTIR_WEB=$<TARGET_FILE:ustir-web>;USTIR_WEB_ARTIFACTS=${CMAKE_BINARY_DIR}/artifacts")
endif()
