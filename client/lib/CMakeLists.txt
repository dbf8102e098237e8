# The client library: gRPC and UDP clients, the replay adapter's signal source.
add_library(fisherposer_client
  tracking_client.cc
  udp_tracker_sender.cc
  replay_source.cc
  replay_runner.cc
  resilient_session.cc
)
target_include_directories(fisherposer_client PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fisherposer_client PUBLIC fisherposer_wire fisherposer_motion_data Boost::boost)
fisherposer_target_defaults(fisherposer_client)
