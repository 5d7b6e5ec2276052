find_package(Catch2 2 CONFIG REQUIRED)
include(Catch)

# One test executable per library, named like it; every test case is labelled "unit" so that
# the sanitizer build can run them all (ctest -L unit).
function(facecast_test target)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${target} ${T_SOURCES})
  if(FACECAST_SANITIZE)
    target_sources(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support/sanitizer_defaults.cpp)
  endif()
  target_link_libraries(${target} PRIVATE ${T_LIBS} Catch2::Catch2WithMain)
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
  target_compile_definitions(${target} PRIVATE
    FACECAST_SHARED_DIR="${FACECAST_SHARED_DIR}"
    FACECAST_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
    FACECAST_BINARY_DIR="${CMAKE_BINARY_DIR}")
  catch_discover_tests(${target} PROPERTIES LABELS unit)
endfunction()

facecast_test(facecast_cli_tests
  SOURCES cli/cli_test.cpp
  LIBS facecast::cli)

facecast_test(facecast_codec_tests
  SOURCES
    codec/fap_table_test.cpp
    codec/fap_track_test.cpp
    codec/fap_interpolation_test.cpp
    codec/rate_plan_test.cpp
    codec/arith_test.cpp
    codec/fba_roundtrip_test.cpp
    codec/fba_streaming_test.cpp
    codec/fba_corrupt_test.cpp
  LIBS facecast::codec)
# The arithmetic-coder test reaches into codec's internal headers.
target_include_directories(facecast_codec_tests PRIVATE ${CMAKE_SOURCE_DIR}/codec/src)

facecast_test(facecast_formats_tests
  SOURCES
    formats/audio_test.cpp
    formats/errors_test.cpp
    formats/fap_file_test.cpp
    formats/fba_vectors_test.cpp
    formats/ogg_test.cpp
    formats/ogg_interpolation_test.cpp
    formats/head_test.cpp
    formats/wire_test.cpp
    formats/fuzz_regression_test.cpp
  LIBS facecast::formats facecast::head_writer)

find_package(PkgConfig REQUIRED)
pkg_check_modules(TEST_OPUS REQUIRED IMPORTED_TARGET opus)
pkg_check_modules(TEST_SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(TEST_OGG REQUIRED IMPORTED_TARGET ogg)
# The fuzz regressions replay head and wire inputs too.
target_compile_definitions(facecast_formats_tests PRIVATE FACECAST_FUZZ_HEAD_LOADER FACECAST_FUZZ_WIRE)
# The container test makes real Opus packets; the audio test writes sound files; the
# interpolation table's test writes malformed headers on real Ogg pages (libogg).
target_link_libraries(facecast_formats_tests PRIVATE PkgConfig::TEST_OPUS PkgConfig::TEST_SNDFILE
  PkgConfig::TEST_OGG)

facecast_test(facecast_encoder_tests
  SOURCES
    encoder/espeak_test.cpp
    encoder/pocketsphinx_test.cpp
    encoder/opus_test.cpp
    encoder/mouth_estimator_test.cpp
    encoder/gcin_voice_test.cpp
    encoder/pinyin_alignment_test.cpp
    encoder/mouth_estimator_human_test.cpp
    encoder/visemes_test.cpp
    encoder/dominance_test.cpp
    encoder/fitting_test.cpp
    encoder/evaluation_test.cpp
    encoder/pipeline_test.cpp
    encoder/nonverbal_test.cpp
    encoder/face_error_test.cpp
    encoder/language_id_test.cpp
  LIBS facecast::encoder PkgConfig::TEST_SNDFILE PkgConfig::TEST_OPUS)

# The command-line tools, run as a user would.
add_test(NAME facecast_fba_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/facecast_fba_test.sh $<TARGET_FILE:facecast-fba> ${FACECAST_SHARED_DIR})
set_tests_properties(facecast_fba_cli PROPERTIES LABELS "unit;cli")

facecast_test(facecast_heads_tests
  SOURCES heads/head_builder_test.cpp
  LIBS facecast::heads facecast::head_writer)

# The player's tests draw the sample head (heads/): a test may link heads, the player does not.
facecast_test(facecast_player_tests
  SOURCES
    player/face_rig_test.cpp
    player/render_test.cpp
    player/head_look_test.cpp
    player/av_sync_test.cpp
    player/interpolation_face_test.cpp
    player/window_context_test.cpp
  LIBS facecast::player facecast::heads)
# The window tests, under an X server without a screen. Two `xvfb-run -a` started at once can
# both take the first free display and one then talks to the other's server, which goes away
# with it ("Failed to open display :99", seen in CI): the tests with an X server hold one lock.
# And -noreset: by default the server resets when its last client leaves, and a window opened
# again just then (GLFW initialised anew) could not connect: 1 run in 15 on a loaded machine.
add_test(NAME facecast_window_contexts
  COMMAND xvfb-run -a -s "-screen 0 640x480x24 -noreset" $<TARGET_FILE:facecast_player_tests>
          "[.window]")
set_tests_properties(facecast_window_contexts PROPERTIES LABELS window TIMEOUT 60
  RESOURCE_LOCK x_server)
# live/: its client's URL parser, the server (with the encoder's session, so this binary links
# both), and the player following a live room of the real server (the player itself never links
# the encoder).
facecast_test(facecast_live_tests
  SOURCES live/url_test.cpp live/server_test.cpp live/server_attack_test.cpp player/live_room_test.cpp
  LIBS facecast::live facecast::player facecast::encoder PkgConfig::TEST_SNDFILE PkgConfig::TEST_OPUS)

# live/'s cluster (Redis): a redis-server the tests start, nodes in-process and facecast-serve
# processes. Labelled "cluster", not "unit": the Release run has them, the sanitizer run not.
add_executable(facecast_cluster_tests live/cluster_test.cpp)
target_link_libraries(facecast_cluster_tests PRIVATE facecast::live facecast::encoder
  Catch2::Catch2WithMain)
target_include_directories(facecast_cluster_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support)
target_include_directories(facecast_cluster_tests SYSTEM PRIVATE /usr/include/nlohmann)
target_compile_definitions(facecast_cluster_tests PRIVATE FACECAST_BINARY_DIR="${CMAKE_BINARY_DIR}")
add_dependencies(facecast_cluster_tests facecast-serve)
catch_discover_tests(facecast_cluster_tests PROPERTIES LABELS cluster TIMEOUT 120)

facecast_test(facecast_conformance_tests
  SOURCES conformance/conformance_test.cpp
  LIBS facecast::conformance)
add_test(NAME facecast_conform_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/facecast_conform_test.sh $<TARGET_FILE:facecast-conform>
          $<TARGET_FILE:facecast-fba> ${FACECAST_SHARED_DIR} ${CMAKE_SOURCE_DIR}/conformance/testcases)
set_tests_properties(facecast_conform_cli PROPERTIES LABELS "unit;cli")
add_test(NAME facecast_encode_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/facecast_encode_test.sh $<TARGET_FILE:facecast-encode>
          $<TARGET_FILE:facecast-conform> $<TARGET_FILE:facecast-fba>)
set_tests_properties(facecast_encode_cli PROPERTIES LABELS "unit;cli")
# facecast-publish links live/ and formats/, not the recognizer or espeak-ng.
add_test(NAME facecast_publish_links_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/publish_links_test.sh $<TARGET_FILE:facecast-publish>)
set_tests_properties(facecast_publish_links_cli PROPERTIES LABELS "unit;cli")
add_test(NAME facecast_play_live_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/facecast_play_live_test.sh $<TARGET_FILE:facecast-serve>
          $<TARGET_FILE:facecast-publish> $<TARGET_FILE:facecast-play>)
set_tests_properties(facecast_play_live_cli PROPERTIES LABELS "unit;cli" TIMEOUT 180
  RESOURCE_LOCK x_server)  # its window player runs under xvfb-run -a (see above)
if(FACECAST_SANITIZE)
  # Its window drew 97 frames of a 7 s session in one ASan+UBSan run on 2 cores (over 100 in
  # others): the check is sync, not speed.
  set_tests_properties(facecast_play_live_cli PROPERTIES ENVIRONMENT FACECAST_MIN_DISPLAY_FRAMES=40)
endif()
# facecast-serve's --cluster and --node-name on the command line (usage errors; no broker).
add_test(NAME facecast_serve_cluster_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/facecast_serve_cluster_test.sh $<TARGET_FILE:facecast-serve>)
set_tests_properties(facecast_serve_cluster_cli PROPERTIES LABELS "unit;cli;cluster" TIMEOUT 60)
# facecast-play reads heads and links no Draco encoder (formats' head_writer is apart).
add_test(NAME facecast_play_links_no_encoder_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/play_links_no_encoder_test.sh $<TARGET_FILE:facecast-play>
          $<TARGET_FILE:facecast-head>)
set_tests_properties(facecast_play_links_no_encoder_cli PROPERTIES LABELS "unit;cli")

# The web client (web/; web/build.sh makes build/web, ./build.sh runs it first, the fixture makes
# it when ctest runs alone): the WebAssembly FBA decoder against the conformance vectors and
# cases, and the whole conformance suite through it.
add_test(NAME facecast_web_build COMMAND bash ${CMAKE_SOURCE_DIR}/web/build.sh ${CMAKE_BINARY_DIR}/web)
set_tests_properties(facecast_web_build PROPERTIES LABELS web FIXTURES_SETUP web_client TIMEOUT 300)
add_test(NAME facecast_web_wasm COMMAND node --test ${CMAKE_SOURCE_DIR}/web/test/wasm_decoder.test.mjs)
set_tests_properties(facecast_web_wasm PROPERTIES LABELS web FIXTURES_REQUIRED web_client TIMEOUT 120
  ENVIRONMENT "FACECAST_WEB_DIR=${CMAKE_BINARY_DIR}/web;FACECAST_SHARED_DIR=${FACECAST_SHARED_DIR}")
add_test(NAME facecast_web_wasm_conform
  COMMAND $<TARGET_FILE:facecast-conform> run
          --decoder "node ${CMAKE_SOURCE_DIR}/web/test/wasm_decode_cli.mjs {input} {output}"
          ${CMAKE_SOURCE_DIR}/conformance/testcases)
set_tests_properties(facecast_web_wasm_conform PROPERTIES LABELS web FIXTURES_REQUIRED web_client TIMEOUT 120
  ENVIRONMENT "FACECAST_WEB_DIR=${CMAKE_BINARY_DIR}/web")
# The web client's head reader and rig (web/src/js/head_rig.js) against the C++ FaceRig: the
# default head deformed by both for the frames of player/face_rig_golden.cpp (needs
# web/node_modules, which the fixture's npm ci makes).
find_package(nlohmann_json 3 CONFIG REQUIRED)
add_executable(facecast_rig_golden player/face_rig_golden.cpp)
target_link_libraries(facecast_rig_golden PRIVATE facecast::player nlohmann_json::nlohmann_json)
add_dependencies(facecast_rig_golden facecast_default_head)
add_test(NAME facecast_web_rig_golden COMMAND node --test ${CMAKE_SOURCE_DIR}/web/test/head_rig_golden.test.mjs)
set_tests_properties(facecast_web_rig_golden PROPERTIES LABELS web FIXTURES_REQUIRED web_client TIMEOUT 120
  ENVIRONMENT "FACECAST_RIG_GOLDEN_TOOL=$<TARGET_FILE:facecast_rig_golden>;FACECAST_HEAD=${CMAKE_BINARY_DIR}/share/facecast/head.glb;FACECAST_TEST_OUTPUT=${CMAKE_BINARY_DIR}/test-output")

# The web viewer and the native player draw the same face for the same frame: the native
# renderer's pictures of the golden frames (facecast_rig_golden --render, headless GL) against
# headless Chromium's (real WebGL 2 on SwiftShader) with the viewer's rig and shading.
add_test(NAME facecast_web_render_compare COMMAND node --test ${CMAKE_SOURCE_DIR}/web/test/render_compare.test.mjs)
set_tests_properties(facecast_web_render_compare PROPERTIES LABELS web FIXTURES_REQUIRED web_client TIMEOUT 180
  ENVIRONMENT "FACECAST_RIG_GOLDEN_TOOL=$<TARGET_FILE:facecast_rig_golden>;FACECAST_HEAD=${CMAKE_BINARY_DIR}/share/facecast/head.glb;FACECAST_WEB_DIR=${CMAKE_BINARY_DIR}/web;FACECAST_TEST_OUTPUT=${CMAKE_BINARY_DIR}/test-output")

# The same for the ICT-FaceKit head (../shared), built first: its hidden overlays and eyes.
set(FACECAST_ICT_DIR ${FACECAST_SHARED_DIR}/assets/ict-facekit)
if(EXISTS ${FACECAST_ICT_DIR}/generic_neutral_mesh.obj.gz)
  set(ict_glb ${CMAKE_BINARY_DIR}/test-output/ict/ict.glb)
  add_test(NAME facecast_web_render_compare_ict
    COMMAND bash -c "mkdir -p \"$(dirname \"$2\")\" && \"$0\" ict \"$1\" -o \"$2\" && exec node --test \"$3\""
            $<TARGET_FILE:facecast-head> ${FACECAST_ICT_DIR} ${ict_glb} ${CMAKE_SOURCE_DIR}/web/test/render_compare.test.mjs)
  set_tests_properties(facecast_web_render_compare_ict PROPERTIES LABELS web FIXTURES_REQUIRED web_client TIMEOUT 180
    ENVIRONMENT "FACECAST_RIG_GOLDEN_TOOL=$<TARGET_FILE:facecast_rig_golden>;FACECAST_HEAD=${ict_glb};FACECAST_WEB_DIR=${CMAKE_BINARY_DIR}/web;FACECAST_TEST_OUTPUT=${CMAKE_BINARY_DIR}/test-output/ict")
endif()

# ESLint on the web client and its tests (web/.eslintrc.json). Debian's eslint finds its modules
# in /usr/share/nodejs, which a node not from Debian does not search by itself.
add_test(NAME facecast_web_eslint
  COMMAND env NODE_PATH=/usr/share/nodejs eslint -f unix --max-warnings 0 --ext .js,.mjs src test
  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
set_tests_properties(facecast_web_eslint PROPERTIES LABELS web TIMEOUT 120)

# Every tool given a directory, a FIFO, /dev/null, an unreadable file, bytes to escape, and
# inputs too large to hold under ulimit -v (so not under ASan, which reserves terabytes).
add_test(NAME facecast_bad_inputs_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/bad_inputs_test.sh ${CMAKE_BINARY_DIR}/bin)
set_tests_properties(facecast_bad_inputs_cli PROPERTIES LABELS cli TIMEOUT 300)

# Two minutes of the server soak (bench/soak_bench.cpp): rooms, publishers and viewers coming
# and going, stalls, resets and silent connections; RSS and descriptors flat after the warm-up,
# nothing lost for the well-behaved viewers.
if(FACECAST_BUILD_BENCH)
  add_test(NAME facecast_server_soak_2min COMMAND $<TARGET_FILE:facecast-bench-soak> --minutes 2 --sample 10 --check)
  set_tests_properties(facecast_server_soak_2min PROPERTIES LABELS soak TIMEOUT 240)
endif()

# An installed facecast and its Debian package, run from another folder (needs the web client).
add_test(NAME facecast_install_cli
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/tools/install_test.sh ${CMAKE_BINARY_DIR} ${CMAKE_SOURCE_DIR})
set_tests_properties(facecast_install_cli PROPERTIES LABELS "install;cli" TIMEOUT 300)
# The package check (tests/tools/check_packages.py, which ./build.sh test runs before the tests)
# fails, naming the package, when one that the build uses is taken out of build.sh's list.
add_test(NAME check_packages_names_a_missing_package
  COMMAND sh -c "python3 '${CMAKE_CURRENT_SOURCE_DIR}/tools/check_packages.py' --build '${CMAKE_BINARY_DIR}' --without libwebsockets-dev; test $? -eq 1"
  )
set_tests_properties(check_packages_names_a_missing_package PROPERTIES LABELS install
  PASS_REGULAR_EXPRESSION "not installed by build.sh: .*libwebsockets-dev \\(/usr/include/libwebsockets.h\\)")

# No function over 150 lines without the reason written above it (tests/tools/long_functions.py).
add_test(NAME functions_over_150_lines_say_why
  COMMAND python3 ${CMAKE_CURRENT_SOURCE_DIR}/tools/long_functions.py --repo ${CMAKE_SOURCE_DIR})
set_tests_properties(functions_over_150_lines_say_why PROPERTIES LABELS unit)

# catch_discover_tests splits a test name at ';' into two ctest tests that each match nothing
# and pass without running anything: keep ';' out of test names.
add_test(NAME test_names_have_no_semicolons
  COMMAND sh -c "! grep -rn --include=*.cpp 'TEST_CASE(\"[^\"]*;' '${CMAKE_CURRENT_SOURCE_DIR}'")
set_tests_properties(test_names_have_no_semicolons PROPERTIES LABELS unit)
