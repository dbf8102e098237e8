cmake_minimum_required(VERSION 3.22)
project(fisherposer_live VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(FISHERPOSER_WERROR "Treat warnings in our own targets as errors" ON)
# OFF builds only what ships (the container image's build stage): no GoogleTest, node test
# tools or Chromium needed.
option(FISHERPOSER_BUILD_TESTS "Build the test suite (tests/)" ON)
# Sanitizers for our own targets: OFF, ON (= address,undefined), or a -fsanitize= list such as
# "address,undefined" or "thread" (deploy/scripts/sanitize).
set(FISHERPOSER_SANITIZE OFF CACHE STRING "OFF, ON, or a -fsanitize list (address,undefined | thread)")

# Warnings (and optionally sanitizers) for our own targets only; third-party headers
# come in as SYSTEM includes through their imported targets.
function(fisherposer_target_defaults target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow
                                           -Wnon-virtual-dtor -Wold-style-cast)
  if(FISHERPOSER_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
  if(FISHERPOSER_SANITIZE)
    set(sanitizers ${FISHERPOSER_SANITIZE})
    if(sanitizers STREQUAL "ON")
      set(sanitizers address,undefined)
    endif()
    target_compile_options(${target} PRIVATE -fsanitize=${sanitizers} -fno-omit-frame-pointer)
    target_link_options(${target} PRIVATE -fsanitize=${sanitizers})
  endif()
endfunction()

find_package(Torch REQUIRED)
find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(ZLIB REQUIRED)
# Debian's libzip CMake config insists on the zipcmp tool; pkg-config needs nothing extra.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBZIP REQUIRED IMPORTED_TARGET GLOBAL libzip)
find_package(Boost 1.74 REQUIRED COMPONENTS program_options)
find_package(nlohmann_json 3 REQUIRED)

if(FISHERPOSER_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
endif()

add_compile_definitions(FISHERPOSER_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# npm packages pinned by a folder's package.json + package-lock.json, installed with `npm ci`
# into <build>/npm (node_modules never lands in the source tree). Sets <out_var> to the stamp
# file to depend on.
find_program(NPM_PROGRAM npm)
if(NOT NPM_PROGRAM)
  message(FATAL_ERROR "npm not found: run deploy/scripts/install-deps (it installs Debian's npm)")
endif()
function(fisherposer_npm_ci what out_var)
  set(npm_dir ${CMAKE_CURRENT_BINARY_DIR}/npm)
  add_custom_command(
    OUTPUT ${npm_dir}/installed.stamp
    COMMAND ${CMAKE_COMMAND} -E make_directory ${npm_dir}
    COMMAND ${CMAKE_COMMAND} -E copy ${CMAKE_CURRENT_SOURCE_DIR}/package.json
            ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json ${npm_dir}/
    COMMAND ${NPM_PROGRAM} ci --prefix ${npm_dir} --no-audit --no-fund --prefer-offline --loglevel=error
    COMMAND ${CMAKE_COMMAND} -E touch ${npm_dir}/installed.stamp
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/package.json ${CMAKE_CURRENT_SOURCE_DIR}/package-lock.json
    COMMENT "npm ci: ${what}"
    VERBATIM)
  set(${out_var} ${npm_dir}/installed.stamp PARENT_SCOPE)
endfunction()

add_subdirectory(model)
add_subdirectory(proto)
add_subdirectory(server)
add_subdirectory(client)
add_subdirectory(adapters)
if(FISHERPOSER_BUILD_TESTS)
  add_subdirectory(tests)
endif()
