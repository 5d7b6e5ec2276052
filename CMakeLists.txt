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
set(FACECAST_SHARED_DIR "${CMAKE_SOURCE_DIR}/../shared" CACHE PATH
    "The shared/ folder: reference material, sample files, conformance vectors")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
add_compile_options(-Wall -Wextra -Werror)
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
  # GCC 12 reports std::string concatenation as overlapping memcpy (GCC bug 105329).
  add_compile_options(-Wno-restrict)
endif()
if(FACECAST_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=address,undefined)
endif()

add_subdirectory(codec)
add_subdirectory(formats)
add_subdirectory(encoder)

if(FACECAST_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(FACECAST_BUILD_BENCH)
  add_subdirectory(bench)
endif()
