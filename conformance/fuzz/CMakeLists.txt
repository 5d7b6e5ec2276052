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
foreach(lib facecast_codec facecast_formats facecast_head_writer)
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

# The head loader (formats/src/head_reader.cpp) is being written: its target is built once
# head_reader.cpp defines decode_head (read_head from memory), and skipped (with a note) until then.
file(READ ${PROJECT_SOURCE_DIR}/formats/src/head_reader.cpp _facecast_head_src)
string(FIND "${_facecast_head_src}" "HeadAsset decode_head(" _facecast_head_at)
if(_facecast_head_at GREATER -1)
  set(FACECAST_FUZZ_HEAD ON)
  facecast_fuzz_target(head_loader_fuzz)
else()
  set(FACECAST_FUZZ_HEAD OFF)
  message(STATUS "fuzz: head_loader_fuzz skipped: formats/src/head_reader.cpp does not define decode_head yet")
endif()
# The live protocol's wire messages (formats/src/wire.cpp, issue 5) likewise: once wire.cpp
# defines parse_media and parse_control.
file(READ ${PROJECT_SOURCE_DIR}/formats/src/wire.cpp _facecast_wire_src)
string(FIND "${_facecast_wire_src}" "MediaView parse_media(" _facecast_wire_media)
string(FIND "${_facecast_wire_src}" "Control parse_control(" _facecast_wire_control)
if(_facecast_wire_media GREATER -1 AND _facecast_wire_control GREATER -1)
  set(FACECAST_FUZZ_WIRE ON)
  facecast_fuzz_target(wire_message_fuzz)
else()
  set(FACECAST_FUZZ_WIRE OFF)
  message(STATUS "fuzz: wire_message_fuzz skipped: formats/src/wire.cpp does not define the parsers yet")
endif()
# Re-run the checks when head_reader.cpp or wire.cpp change.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${PROJECT_SOURCE_DIR}/formats/src/head_reader.cpp ${PROJECT_SOURCE_DIR}/formats/src/wire.cpp)

# The seed corpora (make_seeds.cpp): an ordinary program, sanitized like the libraries it links.
add_executable(facecast-fuzz-seeds make_seeds.cpp)
target_link_libraries(facecast-fuzz-seeds PRIVATE facecast::formats facecast::head_writer)
target_compile_options(facecast-fuzz-seeds PRIVATE ${_fuzz_common})
target_link_options(facecast-fuzz-seeds PRIVATE -fsanitize=${FACECAST_FUZZ_SANITIZERS})
if(FACECAST_FUZZ_HEAD)
  target_compile_definitions(facecast-fuzz-seeds PRIVATE FACECAST_FUZZ_HEAD)  # heads via encode_head
endif()
if(FACECAST_FUZZ_WIRE)
  target_compile_definitions(facecast-fuzz-seeds PRIVATE FACECAST_FUZZ_WIRE)  # wire messages
endif()

# `ninja fuzz` builds every target and the seed writer, and nothing else of the project.
get_property(_facecast_fuzz_targets GLOBAL PROPERTY FACECAST_FUZZ_TARGETS)
add_custom_target(fuzz DEPENDS ${_facecast_fuzz_targets} facecast-fuzz-seeds)
file(WRITE ${CMAKE_BINARY_DIR}/fuzz-targets.txt "")
foreach(t ${_facecast_fuzz_targets})
  file(APPEND ${CMAKE_BINARY_DIR}/fuzz-targets.txt "${t}\n")
endforeach()
