# model/: everything FisherPoser, as five libraries: the body (no LibTorch), geometry, the
# network, motion data, training. Depends on LibTorch, Eigen, zlib and libzip only.
# The body without LibTorch: the SMPL-22 skeleton, Eigen forward kinematics and the device
# convention, shared by the model and the server core (which must not link LibTorch).
add_library(fisherposer_body
  skeleton.cc
  kinematics_eigen.cc
  device_convention.cc
  anchored_solve_settings.cc
  anchored_solve.cc
)
target_include_directories(fisherposer_body PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fisherposer_body PUBLIC Eigen3::Eigen)
fisherposer_target_defaults(fisherposer_body)

# The model's parts, in dependency order; each links only the parts below it.
function(fisherposer_model_part target)
  add_library(${target} ${ARGN})
  target_include_directories(${target} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(${target} PUBLIC ${TORCH_CXX_FLAGS})
  fisherposer_target_defaults(${target})
endfunction()

# Geometry in LibTorch: rotations and their nearest-rotation projection, batched forward
# kinematics, the Matrix-Fisher distribution on SO(3) (normaliser, expected-error table,
# confidence recalibration) and the features the network reads from three device poses.
fisherposer_model_part(fisherposer_geometry
  rotations.cc
  special_orthogonalization.cc
  kinematics.cc
  matrix_fisher_normalizer.cc
  expected_error_table.cc
  matrix_fisher.cc
  confidence_calibration.cc
  tracker_features.cc
)
target_link_libraries(fisherposer_geometry PUBLIC fisherposer_body ${TORCH_LIBRARIES} Eigen3::Eigen)

# The network and how it runs: config, causal Transformer with its per-session K/V cache,
# FisherPoser (region tokens, Matrix-Fisher heads, limb refinement), checkpoints, the one
# streaming path (PoseStreamer) and LibTorch's thread settings. What the daemon links.
fisherposer_model_part(fisherposer_network
  model_config.cc
  matmul_precision.cc
  packed_linear.cc
  causal_transformer.cc
  cpu_incremental_step.cc
  stream_cache.cc
  fisherposer_network.cc
  checkpoint_file.cc
  checkpoint.cc
  pose_streamer.cc
  cpu_features.cc
  torch_threads.cc
)
target_link_libraries(fisherposer_network PUBLIC fisherposer_geometry PRIVATE ZLIB::ZLIB ${CMAKE_DL_LIBS})

# Motion data: mocap files (BVH, ASF/AMC, AMASS npz) and joint maps, retargeting to SMPL-22
# in the body convention, augmentation, the validation split, and the device signals a
# headset would report for a motion (tracker synthesis). What `replay` and `retarget` use.
fisherposer_model_part(fisherposer_motion_data
  source_motion.cc
  bvh_loader.cc
  asf_amc_loader.cc
  npz_archive.cc
  amass_arrays.cc
  amass_loader.cc
  joint_map.cc
  smpl_motion.cc
  retarget.cc
  motion_augmentation.cc
  bvh_writer.cc
  motion_loader.cc
  data_split.cc
  tracker_synthesis.cc
)
target_link_libraries(fisherposer_motion_data PUBLIC fisherposer_geometry PRIVATE PkgConfig::LIBZIP)

# Training and evaluation: losses, batches from the motion caches, the trainer, weight
# interpolation between checkpoints, metrics and streaming evaluation (which runs the network
# as the daemon does).
fisherposer_model_part(fisherposer_training
  losses.cc
  training_data.cc
  trainer.cc
  weight_interpolation.cc
  metrics.cc
  streaming_evaluation.cc
)
target_link_libraries(fisherposer_training PUBLIC fisherposer_network fisherposer_motion_data)

# Everything FisherPoser, for the program and the tests.
add_library(fisherposer_model INTERFACE)
target_link_libraries(fisherposer_model INTERFACE fisherposer_training)
