# The OpenXR adapter: a headless OpenXR client beside the headset app (Debian libopenxr-dev).
find_package(OpenXR REQUIRED GLOBAL)
add_library(fisherposer_openxr_adapter openxr_tracker_source.cc)
target_include_directories(fisherposer_openxr_adapter PUBLIC ${PROJECT_SOURCE_DIR})
target_link_libraries(fisherposer_openxr_adapter PUBLIC fisherposer_server_core OpenXR::openxr_loader)
fisherposer_target_defaults(fisherposer_openxr_adapter)
# `XrFoo info{XR_TYPE_FOO};` (the rest value-initialised) is the OpenXR idiom.
target_compile_options(fisherposer_openxr_adapter PRIVATE -Wno-missing-field-initializers)
