# The `fisherposer` command-line program: one subcommand per file, wired in main.cc.
add_executable(fisherposer
  main.cc
  default_model.cc
  options.cc
  bench_model_command.cc
  demo_command.cc
  retarget_command.cc
  train_command.cc
  blend_weights_command.cc
  eval_command.cc
  foot_trajectory_plot.cc
  connection_options.cc
  serve_command.cc
  replay_command.cc
  subscribe_command.cc
  sessions_command.cc
  bench_command.cc
  hid_adapter_command.cc
  openxr_adapter_command.cc
)
target_link_libraries(fisherposer PRIVATE fisherposer_model fisherposer_server fisherposer_client fisherposer_hid_adapter fisherposer_openxr_adapter Boost::program_options nlohmann_json::nlohmann_json)
fisherposer_target_defaults(fisherposer)
# `serve` serves the viewer files the build assembled unless viewer.root says otherwise.
set_source_files_properties(default_model.cc PROPERTIES
  COMPILE_DEFINITIONS FISHERPOSER_VIEWER_DIR="${FISHERPOSER_VIEWER_DIR}")
add_dependencies(fisherposer fisherposer_web_viewer)
