# Benchmarks: speed, bitrate and accuracy. bench/run.sh runs them and prints the tables.
add_library(facecast_bench_tracks STATIC speech_track.cpp)
target_include_directories(facecast_bench_tracks PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(facecast_bench_tracks PUBLIC facecast::codec)

add_executable(facecast-bench-fba fba_bench.cpp)
target_link_libraries(facecast-bench-fba PRIVATE facecast_bench_tracks facecast::formats)

# Phone recognizer benchmark: PocketSphinx on pocketsphinx-testdata (reads the WAVs with libsndfile).
find_package(PkgConfig REQUIRED)
pkg_check_modules(BENCH_SNDFILE REQUIRED IMPORTED_TARGET sndfile)
add_executable(facecast-bench-recognizer recognizer_bench.cpp)
target_link_libraries(facecast-bench-recognizer PRIVATE facecast::encoder PkgConfig::BENCH_SNDFILE)

# Player benchmark: decode + deform + render at 512x512 on llvmpipe.
add_executable(facecast-bench-player player_bench.cpp)
target_link_libraries(facecast-bench-player PRIVATE facecast_bench_tracks facecast::player facecast::heads)

# Viseme agreement per voice, language and backend (held-out espeak-ng speech, librivox).
find_package(Threads REQUIRED)
add_executable(facecast-bench-agreement agreement_bench.cpp)
target_link_libraries(facecast-bench-agreement PRIVATE facecast::encoder facecast::cli Threads::Threads)
target_compile_definitions(facecast-bench-agreement PRIVATE
  FACECAST_ENCODER_DATA="${CMAKE_SOURCE_DIR}/encoder/data")

# Live streaming: end-to-end latency and sync, and 200 viewers on one room.
add_executable(facecast-bench-live-latency live_latency_bench.cpp)
target_link_libraries(facecast-bench-live-latency PRIVATE facecast::encoder facecast::live facecast::player)
add_executable(facecast-bench-soak soak_bench.cpp)
target_link_libraries(facecast-bench-soak PRIVATE facecast::encoder facecast::live Threads::Threads)
# Raw sockets for what no well-behaved client does, shared with the server tests.
target_include_directories(facecast-bench-soak PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)
add_executable(facecast-bench-live-load live_load_bench.cpp)
target_link_libraries(facecast-bench-live-load PRIVATE facecast::encoder facecast::live facecast::player)
# One room on three nodes of a cluster (a redis-server of its own, tests/support's fixture).
add_executable(facecast-bench-cluster cluster_bench.cpp)
target_link_libraries(facecast-bench-cluster PRIVATE facecast::encoder facecast::live facecast::player)
target_include_directories(facecast-bench-cluster PRIVATE ${CMAKE_SOURCE_DIR}/tests/support)

# Agreement on held-out real human speakers (gcin-voice Mandarin, the librivox reader).
add_executable(facecast-bench-human human_bench.cpp)
target_link_libraries(facecast-bench-human PRIVATE facecast::encoder facecast::cli Threads::Threads)

# The face besides the mouth: bits per FAP group, blink statistics.
add_executable(facecast-bench-nonverbal nonverbal_bench.cpp)
target_link_libraries(facecast-bench-nonverbal PRIVATE facecast::encoder facecast::cli)
target_compile_definitions(facecast-bench-nonverbal PRIVATE
  FACECAST_ENCODER_DATA="${CMAKE_SOURCE_DIR}/encoder/data")

# The bitrate users get (issue 16): face, audio and whole .ogg against the worst FAP's error.
add_executable(facecast-bench-bitrate bitrate_bench.cpp)
target_link_libraries(facecast-bench-bitrate PRIVATE facecast::encoder facecast::cli)
target_compile_definitions(facecast-bench-bitrate PRIVATE
  FACECAST_ENCODER_DATA="${CMAKE_SOURCE_DIR}/encoder/data")

# English or Mandarin per utterance (facecast-encode --lang auto), and the model's training.
add_executable(facecast-bench-language language_bench.cpp)
target_link_libraries(facecast-bench-language PRIVATE facecast::encoder facecast::cli)
target_compile_definitions(facecast-bench-language PRIVATE
  FACECAST_ENCODER_DATA="${CMAKE_SOURCE_DIR}/encoder/data")
