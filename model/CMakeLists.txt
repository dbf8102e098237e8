# model/: everything FisherPoser (kinematics, rotations, Matrix-Fisher, features, network,
# checkpoints). Depends on LibTorch and Eigen only.
# The body without LibTorch: the SMPL-22 skeleton, Eigen forward kinematics and the device
# convention, shared by the model and the server core (which must not link LibTorch).
add_library(fisherposer_body
  skeleton.cc
  kinematics_eigen.cc
  device_convention.cc
  anchored_solve.cc
)
target_include_directories(fisherposer_body PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fisherposer_body PUBLIC Eigen3::Eigen)
fisherposer_target_defaults(fisherposer_body)

add_library(fisherposer_model
  kinematics.cc
  rotations.cc
  special_orthogonalization.cc
  matrix_fisher_normalizer.cc
  matrix_fisher.cc
  confidence_calibration.cc
  tracker_features.cc
  model_config.cc
  causal_transformer.cc
  expected_error_table.cc
  fisherposer_network.cc
  checkpoint.cc
  pose_streamer.cc
  stream_cache.cc
  tracker_synthesis.cc
  source_motion.cc
  bvh_loader.cc
  asf_amc_loader.cc
  amass_loader.cc
  joint_map.cc
  smpl_motion.cc
  retarget.cc
  data_split.cc
  motion_augmentation.cc
  bvh_writer.cc
  motion_loader.cc
  losses.cc
  training_data.cc
  trainer.cc
  metrics.cc
  streaming_evaluation.cc
  torch_threads.cc
)
target_include_directories(fisherposer_model PUBLIC ${PROJECT_SOURCE_DIR})
target_compile_options(fisherposer_model PUBLIC ${TORCH_CXX_FLAGS})
target_link_libraries(fisherposer_model PUBLIC fisherposer_body ${TORCH_LIBRARIES} Eigen3::Eigen PRIVATE ZLIB::ZLIB PkgConfig::LIBZIP ${CMAKE_DL_LIBS})
fisherposer_target_defaults(fisherposer_model)
