# The hidapi adapter: 6-DoF trackers that speak HID, report layout from a config.
pkg_check_modules(HIDAPI REQUIRED IMPORTED_TARGET GLOBAL hidapi-hidraw)
add_library(fisherposer_hid_adapter report_layout.cc hid_tracker_source.cc hidapi_backend.cc)
target_include_directories(fisherposer_hid_adapter PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fisherposer_hid_adapter PUBLIC fisherposer_server_core PRIVATE PkgConfig::HIDAPI yaml-cpp)
fisherposer_target_defaults(fisherposer_hid_adapter)
