# The web viewer's files, assembled in build/share/viewer for the daemon to serve: the page
# itself plus three.js from npm (pinned by package-lock.json, installed with `npm ci` into the
# build tree; nothing is fetched at run time).
set(FISHERPOSER_VIEWER_DIR ${PROJECT_BINARY_DIR}/share/viewer CACHE INTERNAL "web viewer files")
set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
set(three_dir ${npm_dir}/node_modules/three)

fisherposer_npm_ci("three.js for the web viewer" npm_stamp)

set(vendor ${FISHERPOSER_VIEWER_DIR}/vendor/three)
set(vendored
  ${vendor}/three.module.js ${vendor}/three.core.js ${vendor}/LICENSE
  ${vendor}/addons/controls/OrbitControls.js)
add_custom_command(
  OUTPUT ${vendored}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${vendor}/addons/controls
  COMMAND ${CMAKE_COMMAND} -E copy ${three_dir}/build/three.module.js ${three_dir}/build/three.core.js
          ${three_dir}/LICENSE ${vendor}/
  COMMAND ${CMAKE_COMMAND} -E copy ${three_dir}/examples/jsm/controls/OrbitControls.js
          ${vendor}/addons/controls/
  DEPENDS ${npm_stamp}
  COMMENT "web viewer: vendoring three.js"
  VERBATIM)

set(page_files index.html viewer.js viewer.css)
set(page_outputs)
foreach(f ${page_files})
  add_custom_command(
    OUTPUT ${FISHERPOSER_VIEWER_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/${f} ${FISHERPOSER_VIEWER_DIR}/${f}
    DEPENDS ${f}
    VERBATIM)
  list(APPEND page_outputs ${FISHERPOSER_VIEWER_DIR}/${f})
endforeach()

add_custom_target(fisherposer_web_viewer ALL DEPENDS ${vendored} ${page_outputs})
