# The Python client package `ustir`: the hand-written modules of
# clients/python/ustir/ plus the ustir.v1 messages and stubs generated with
# protoc and grpc_python_plugin (Debian's protobuf-compiler-grpc), laid out
# under ${CMAKE_BINARY_DIR}/python so that PYTHONPATH=build/python imports
# it. It needs python3-grpcio and python3-protobuf at run time
# (deploy/setup.sh installs them).
find_program(USTIR_GRPC_PYTHON_PLUGIN grpc_python_plugin)
if(NOT USTIR_GRPC_PYTHON_PLUGIN)
  message(STATUS "grpc_python_plugin not found: the Python client is not built")
  return()
endif()

set(USTIR_PYTHON_DIR ${CMAKE_BINARY_DIR}/python CACHE INTERNAL "the built Python package's root")
set(out ${USTIR_PYTHON_DIR}/ustir)
set(generated)
foreach(stem spec jobs worker)
  list(APPEND generated ${out}/v1/${stem}_pb2.py ${out}/v1/${stem}_pb2_grpc.py)
endforeach()
add_custom_command(
  OUTPUT ${generated}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${out}/v1
  COMMAND protobuf::protoc
    --proto_path=${PROJECT_SOURCE_DIR}/proto
    --python_out=${USTIR_PYTHON_DIR}
    --grpc_python_out=${USTIR_PYTHON_DIR}
    --plugin=protoc-gen-grpc_python=${USTIR_GRPC_PYTHON_PLUGIN}
    ${PROJECT_SOURCE_DIR}/proto/ustir/v1/spec.proto ${PROJECT_SOURCE_DIR}/proto/ustir/v1/jobs.proto
    ${PROJECT_SOURCE_DIR}/proto/ustir/v1/worker.proto
  COMMAND ${CMAKE_COMMAND} -E touch ${out}/v1/__init__.py
  DEPENDS ${PROJECT_SOURCE_DIR}/proto/ustir/v1/spec.proto ${PROJECT_SOURCE_DIR}/proto/ustir/v1/jobs.proto
    ${PROJECT_SOURCE_DIR}/proto/ustir/v1/worker.proto
  COMMENT "protoc --python_out ustir.v1"
  VERBATIM)

set(sources ${CMAKE_CURRENT_SOURCE_DIR}/ustir/__init__.py ${CMAKE_CURRENT_SOURCE_DIR}/ustir/client.py)
set(copied)
foreach(src ${sources})
  get_filename_component(name ${src} NAME)
  add_custom_command(
    OUTPUT ${out}/${name}
    COMMAND ${CMAKE_COMMAND} -E copy ${src} ${out}/${name}
    DEPENDS ${src}
    VERBATIM)
  list(APPEND copied ${out}/${name})
endforeach()
add_custom_target(ustir_python ALL DEPENDS ${generated} ${copied})

if(USTIR_BUILD_TESTS)
  include(PythonTest)
  ustir_add_python_test(python.client ${CMAKE_CURRENT_SOURCE_DIR}
    ENVIRONMENT "PYTHONPATH=${USTIR_PYTHON_DIR}")
endif()
