# proto/: the wire contract (package fisherposer.v1), generated into one library.
find_package(Protobuf REQUIRED)
find_package(gRPC CONFIG REQUIRED)
find_program(GRPC_CPP_PLUGIN grpc_cpp_plugin REQUIRED)

set(PROTO_SRC ${CMAKE_CURRENT_SOURCE_DIR}/fisherposer/v1/tracking.proto
              ${CMAKE_CURRENT_SOURCE_DIR}/fisherposer/v1/cluster.proto)
set(GEN_DIR ${CMAKE_CURRENT_BINARY_DIR}/gen)
set(GEN_FILES
  ${GEN_DIR}/fisherposer/v1/tracking.pb.cc ${GEN_DIR}/fisherposer/v1/tracking.pb.h
  ${GEN_DIR}/fisherposer/v1/tracking.grpc.pb.cc ${GEN_DIR}/fisherposer/v1/tracking.grpc.pb.h
  ${GEN_DIR}/fisherposer/v1/cluster.pb.cc ${GEN_DIR}/fisherposer/v1/cluster.pb.h
  ${GEN_DIR}/fisherposer/v1/cluster.grpc.pb.cc ${GEN_DIR}/fisherposer/v1/cluster.grpc.pb.h)
add_custom_command(
  OUTPUT ${GEN_FILES}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${GEN_DIR}
  COMMAND protobuf::protoc --proto_path=${CMAKE_CURRENT_SOURCE_DIR} --cpp_out=${GEN_DIR}
          --grpc_out=${GEN_DIR} --plugin=protoc-gen-grpc=${GRPC_CPP_PLUGIN} ${PROTO_SRC}
  DEPENDS ${PROTO_SRC}
  COMMENT "Generating fisherposer.v1 protobuf and gRPC code")

add_library(fisherposer_proto ${GEN_FILES})
target_include_directories(fisherposer_proto SYSTEM PUBLIC ${GEN_DIR})
target_link_libraries(fisherposer_proto PUBLIC protobuf::libprotobuf gRPC::grpc++)
