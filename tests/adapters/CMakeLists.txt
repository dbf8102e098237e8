add_executable(hid_adapter_test hid_adapter_test.cc)
target_link_libraries(hid_adapter_test PRIVATE fisherposer_hid_adapter fisherposer_server fisherposer_client
                      GTest::gtest GTest::gtest_main)
fisherposer_target_defaults(hid_adapter_test)
gtest_discover_tests(hid_adapter_test PROPERTIES LABELS integration DISCOVERY_TIMEOUT 60)
