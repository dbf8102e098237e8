# Input adapters: they produce OpenXR-convention tracker samples and stream them to the
# daemon with the client library (docs/adapters.md).
add_subdirectory(hid)
add_subdirectory(openxr)
