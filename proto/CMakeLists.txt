# ustir::proto — the ustir.v1 gRPC API, generated with protoc and
# grpc_cpp_plugin from Debian's packages. Headers are included as
# "ustir/v1/<file>.pb.h" / ".grpc.pb.h".
set(USTIR_PROTO_FILES
  ${CMAKE_CURRENT_SOURCE_DIR}/ustir/v1/spec.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/ustir/v1/jobs.proto
  ${CMAKE_CURRENT_SOURCE_DIR}/ustir/v1/worker.proto)

set(USTIR_PROTO_OUT ${CMAKE_CURRENT_BINARY_DIR}/gen)
file(MAKE_DIRECTORY ${USTIR_PROTO_OUT}/ustir/v1)

set(USTIR_PROTO_SOURCES)
foreach(proto ${USTIR_PROTO_FILES})
  get_filename_component(stem ${proto} NAME_WE)
  set(base ${USTIR_PROTO_OUT}/ustir/v1/${stem})
  set(outputs ${base}.pb.cc ${base}.pb.h ${base}.grpc.pb.cc ${base}.grpc.pb.h)
  add_custom_command(
    OUTPUT ${outputs}
    COMMAND protobuf::protoc
      --proto_path=${CMAKE_CURRENT_SOURCE_DIR}
      --cpp_out=${USTIR_PROTO_OUT}
      --grpc_out=${USTIR_PROTO_OUT}
      --plugin=protoc-gen-grpc=${USTIR_GRPC_CPP_PLUGIN}
      ${proto}
    DEPENDS ${proto} ${USTIR_PROTO_FILES}
    COMMENT "protoc ${stem}.proto"
    VERBATIM)
  list(APPEND USTIR_PROTO_SOURCES ${base}.pb.cc ${base}.grpc.pb.cc)
endforeach()

add_library(ustir_proto STATIC ${USTIR_PROTO_SOURCES})
add_library(ustir::proto ALIAS ustir_proto)
# Generated code is not ours to keep warning-clean: with optimisation GCC's
# -Wnull-dereference fires inside grpcpp/impl/call_op_set.h once inlined
# into the generated stubs, so the generated sources get ustir::warnings
# without -Werror (and that one warning off); its headers are SYSTEM for
# consumers.
target_include_directories(ustir_proto SYSTEM PUBLIC ${USTIR_PROTO_OUT})
target_link_libraries(ustir_proto
  PUBLIC protobuf::libprotobuf gRPC::grpc++
  PRIVATE ustir::warnings ustir::sanitizers)
# (Source options come after the target's and its interfaces' on the command line.)
set_source_files_properties(${USTIR_PROTO_SOURCES} PROPERTIES
  COMPILE_OPTIONS "-Wno-error;-Wno-null-dereference")
