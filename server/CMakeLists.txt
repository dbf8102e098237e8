# server/ core: sessions, clocks, batching, replay protection, the UDP datagram format.
# Knows nothing of protobuf, sockets or LibTorch (the link line enforces it).
add_library(fisherposer_server_core
  session/tracker_history.cc
  session/model_clock.cc
  session/sample_validation.cc
  session/model_window.cc
  session/openxr_conversion.cc
  net/anti_replay_window.cc
  net/udp_datagram.cc
)
target_include_directories(fisherposer_server_core PUBLIC ${PROJECT_SOURCE_DIR})
find_package(OpenSSL REQUIRED)
target_link_libraries(fisherposer_server_core PUBLIC Eigen3::Eigen PRIVATE OpenSSL::Crypto)
fisherposer_target_defaults(fisherposer_server_core)

# server/inference: where the server meets the model (LibTorch).
add_library(fisherposer_server_inference inference/pose_solver.cc)
target_link_libraries(fisherposer_server_inference PUBLIC fisherposer_server_core fisherposer_model)
fisherposer_target_defaults(fisherposer_server_inference)
