add_subdirectory(web-viewer)
add_subdirectory(lib)
add_subdirectory(cli)
