# conformance/fuzz/: libFuzzer targets for the parsers of untrusted input (README.md beside this
# file). Configured only with -DFACECAST_FUZZ=ON and clang; `./build.sh test` builds them in
# build-fuzz/ and run.sh runs them.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "FACECAST_FUZZ needs clang (libFuzzer): configure with CC=clang CXX=clang++")
endif()

set(FACECAST_FUZZ_SANITIZERS "address,undefined" CACHE STRING
    "Sanitizers for the fuzz build (besides libFuzzer's coverage instrumentation)")
set(_fuzz_common -fsanitize=${FACECAST_FUZZ_SANITIZERS} -fno-sanitize-recover=all
                 -fno-omit-frame-pointer -g)

# The libraries under test get the coverage instrumentation (so that libFuzzer is guided by
# their branches, not only the harness's) and the sanitizers.
foreach(lib facecast_codec facecast_formats)
  target_compile_options(${lib} PRIVATE -fsanitize=fuzzer-no-link ${_fuzz_common})
endforeach()

function(facecast_fuzz_target name)
  add_executable(${name} ${name}.cpp)
  target_link_libraries(${name} PRIVATE facecast::formats)
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer ${_fuzz_common})
  target_link_options(${name} PRIVATE -fsanitize=fuzzer,${FACECAST_FUZZ_SANITIZERS})
  set_property(GLOBAL APPEND PROPERTY FACECAST_FUZZ_TARGETS ${name})
endfunction()

facecast_fuzz_target(fba_decoder_fuzz)
facecast_fuzz_target(fap_reader_fuzz)
facecast_fuzz_target(ogg_demux_fuzz)

# The head loader (formats/src/head.cpp) is being written: its target is built once head.cpp
# defines read_head, and skipped (with a note) while the file is still a placeholder.
file(READ ${PROJECT_SOURCE_DIR}/formats/src/head.cpp _facecast_head_src)
string(FIND "${_facecast_head_src}" "read_head(" _facecast_head_at)
if(_facecast_head_at GREATER -1)
  facecast_fuzz_target(head_loader_fuzz)
else()
  message(STATUS "fuzz: head_loader_fuzz skipped: formats/src/head.cpp does not define read_head yet")
endif()
# Re-run the check when head.cpp changes.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/formats/src/head.cpp)

# The seed corpora (make_seeds.cpp): an ordinary program, sanitized like the libraries it links.
add_executable(facecast-fuzz-seeds make_seeds.cpp)
target_link_libraries(facecast-fuzz-seeds PRIVATE facecast::formats)
target_compile_options(facecast-fuzz-seeds PRIVATE ${_fuzz_common})
target_link_options(facecast-fuzz-seeds PRIVATE -fsanitize=${FACECAST_FUZZ_SANITIZERS})

# `ninja fuzz` builds every target and the seed writer, and nothing else of the project.
get_property(_facecast_fuzz_targets GLOBAL PROPERTY FACECAST_FUZZ_TARGETS)
add_custom_target(fuzz DEPENDS ${_facecast_fuzz_targets} facecast-fuzz-seeds)
file(WRITE ${CMAKE_BINARY_DIR}/fuzz-targets.txt "")
foreach(t ${_facecast_fuzz_targets})
  file(APPEND ${CMAKE_BINARY_DIR}/fuzz-targets.txt "${t}\n")
endforeach()
