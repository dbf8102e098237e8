add_executable(hid_adapter_test hid_adapter_test.cc)
target_link_libraries(hid_adapter_test PRIVATE fisherposer_model fisherposer_hid_adapter fisherposer_server fisherposer_client
                      GTest::gtest GTest::gtest_main)
fisherposer_target_defaults(hid_adapter_test)
gtest_discover_tests(hid_adapter_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)

# A fake OpenXR runtime the real loader loads through XR_RUNTIME_JSON.
add_library(fake_openxr_runtime MODULE fake_openxr_runtime.cc)
target_link_libraries(fake_openxr_runtime PRIVATE OpenXR::headers)
target_compile_options(fake_openxr_runtime PRIVATE -Wall -Wextra -Werror)
add_executable(openxr_adapter_test openxr_adapter_test.cc)
target_link_libraries(openxr_adapter_test PRIVATE fisherposer_model fisherposer_openxr_adapter fisherposer_server fisherposer_client
                      GTest::gtest GTest::gtest_main)
target_compile_definitions(openxr_adapter_test PRIVATE FAKE_OPENXR_RUNTIME="$<TARGET_FILE:fake_openxr_runtime>")
add_dependencies(openxr_adapter_test fake_openxr_runtime)
fisherposer_target_defaults(openxr_adapter_test)
gtest_discover_tests(openxr_adapter_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
