fisherposer_add_test(matrix_fisher_test unit matrix_fisher_test.cc)
fisherposer_add_test(rotations_test unit rotations_test.cc)
fisherposer_add_test(kinematics_test unit kinematics_test.cc)
fisherposer_add_test(tracker_features_test unit tracker_features_test.cc)
fisherposer_add_test(fisherposer_network_test unit fisherposer_network_test.cc)
fisherposer_add_test(checkpoint_test unit checkpoint_test.cc)
target_link_libraries(checkpoint_test PRIVATE ZLIB::ZLIB)
fisherposer_add_test(motion_files_test unit motion_files_test.cc)
fisherposer_add_test(losses_test unit losses_test.cc)
fisherposer_add_test(amass_loader_test unit amass_loader_test.cc)
target_link_libraries(amass_loader_test PRIVATE PkgConfig::LIBZIP)
fisherposer_add_test(body_convention_test unit body_convention_test.cc)
fisherposer_add_test(device_convention_test unit device_convention_test.cc)
fisherposer_add_test(motion_augmentation_test unit motion_augmentation_test.cc)
fisherposer_add_test(anchored_solve_test unit anchored_solve_test.cc)
fisherposer_add_test(incremental_step_test unit incremental_step_test.cc)
fisherposer_add_test(cpu_incremental_step_test unit cpu_incremental_step_test.cc)
# The same with the AVX2 kernel and vector loops an AVX2-only machine gets.
add_test(NAME CpuIncrementalStepWithTheAvx2Kernel COMMAND cpu_incremental_step_test)
set_tests_properties(CpuIncrementalStepWithTheAvx2Kernel PROPERTIES LABELS unit ENVIRONMENT FISHERPOSER_MAX_CPU_ISA=avx2)
fisherposer_add_test(expected_error_table_test unit expected_error_table_test.cc)
fisherposer_add_test(matmul_precision_test unit matmul_precision_test.cc)
# The network's packed float32 step again with the kernel an AVX2-only machine gets (on an
# AVX-512 machine the cap selects it; model/packed_linear.h).
add_test(NAME MatmulPrecisionWithTheAvx2Kernel
         COMMAND matmul_precision_test
                 --gtest_filter=MatmulPrecision.*:PackedLinearWeights.*:LinearCopies.*)
set_tests_properties(MatmulPrecisionWithTheAvx2Kernel PROPERTIES LABELS unit ENVIRONMENT FISHERPOSER_MAX_CPU_ISA=avx2)
fisherposer_add_test(cpu_features_test unit cpu_features_test.cc)
