# The web viewer in headless Chromium (Debian's chromium, software WebGL), driven by
# puppeteer-core; pngjs reads the screenshots. Both come from npm (package-lock.json), installed
# into the build tree next to a copy of the test script so node finds them.
find_program(NODE_PROGRAM node)
find_program(CHROMIUM_PROGRAM chromium)
if(NOT NODE_PROGRAM OR NOT CHROMIUM_PROGRAM)
  message(FATAL_ERROR "node and chromium are needed for the viewer test: run deploy/scripts/install-deps")
endif()

set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
fisherposer_npm_ci("puppeteer-core and pngjs for the viewer test" npm_stamp)
add_custom_command(
  OUTPUT ${npm_dir}/viewer_test.mjs
  COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/viewer_test.mjs ${npm_dir}/
  DEPENDS viewer_test.mjs ${npm_stamp}
  VERBATIM)
add_custom_target(fisherposer_viewer_test ALL DEPENDS ${npm_dir}/viewer_test.mjs)

add_test(NAME web_viewer
         COMMAND ${NODE_PROGRAM} ${npm_dir}/viewer_test.mjs --bin $<TARGET_FILE:fisherposer>)
set_tests_properties(web_viewer PROPERTIES LABELS integration TIMEOUT 240
                     ENVIRONMENT "CHROMIUM=${CHROMIUM_PROGRAM}")
