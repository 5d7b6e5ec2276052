cmake_minimum_required(VERSION 3.25)
project(facecast VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(FACECAST_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(FACECAST_BUILD_TESTS "Build the Catch2 tests" ON)
option(FACECAST_BUILD_BENCH "Build the benchmarks" ON)
option(FACECAST_FUZZ "Build the libFuzzer targets of conformance/fuzz (clang only)" OFF)
option(FACECAST_BUILD_WEB "Build the web client (web/build.sh: npm ci, emcc) into build/web" ON)
set(FACECAST_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "The shared/ folder: reference material, sample files, conformance vectors")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
# The data folder (formats/include/facecast/formats/data_dir.hpp): P/share/facecast when
# installed, and the same layout in the build tree (build/bin beside build/share/facecast), so
# the tools find their models, head, web client and suite the same way in both.
include(GNUInstallDirs)
set(FACECAST_INSTALL_DATA_DIR ${CMAKE_INSTALL_DATADIR}/facecast)
set(FACECAST_BUILD_DATA_DIR ${CMAKE_BINARY_DIR}/share/facecast)
file(MAKE_DIRECTORY ${FACECAST_BUILD_DATA_DIR})
add_compile_options(-Wall -Wextra -Werror)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports std::string concatenation as overlapping memcpy (GCC bug 105329).
  add_compile_options(-Wno-restrict)
endif()
if(FACECAST_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(cli)
add_subdirectory(codec)
add_subdirectory(formats)
add_subdirectory(heads)
add_subdirectory(live)
add_subdirectory(encoder)
add_subdirectory(player)
add_subdirectory(conformance)

# The web client (web/build.sh: three.js from the npm lock file, the FBA decoder compiled with
# emcc, the pages, the default head) into build/web; facecast-serve serves it from the data
# folder's web/ (a link in the build tree).
if(FACECAST_BUILD_WEB)
  add_custom_target(facecast_web ALL
    COMMAND ${CMAKE_COMMAND} -E env FACECAST_HEAD=${FACECAST_BUILD_DATA_DIR}/head.glb
            bash ${CMAKE_SOURCE_DIR}/web/build.sh ${CMAKE_BINARY_DIR}/web
    DEPENDS facecast_default_head
    COMMENT "web client (web/build.sh -> build/web)" USES_TERMINAL)
  file(CREATE_LINK ${CMAKE_BINARY_DIR}/web ${FACECAST_BUILD_DATA_DIR}/web SYMBOLIC)
  install(DIRECTORY ${CMAKE_BINARY_DIR}/web/ DESTINATION ${FACECAST_INSTALL_DATA_DIR}/web)
endif()

include(cmake/Package.cmake)

if(FACECAST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FACECAST_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(FACECAST_FUZZ)
  add_subdirectory(conformance/fuzz)
endif()
