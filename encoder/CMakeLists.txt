# encoder/: speech -> phones -> visemes -> FAPs (dominance model) -> FBA + Opus, and the live
# server. Depends on codec/ and formats/.
find_package(PkgConfig REQUIRED)
# Debian's sphinxbase.pc names /usr/include/sphinxbase, which does not exist (the headers are
# under the multiarch directory); an IMPORTED_TARGET would refuse it, so keep the paths that do.
pkg_check_modules(POCKETSPHINX REQUIRED pocketsphinx sphinxbase)
set(POCKETSPHINX_EXISTING_INCLUDE_DIRS "")
foreach(dir IN LISTS POCKETSPHINX_INCLUDE_DIRS)
  if(EXISTS "${dir}")
    list(APPEND POCKETSPHINX_EXISTING_INCLUDE_DIRS "${dir}")
  endif()
endforeach()
pkg_check_modules(ESPEAK REQUIRED IMPORTED_TARGET espeak-ng)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SOXR REQUIRED IMPORTED_TARGET soxr)
pkg_check_modules(OPUS REQUIRED IMPORTED_TARGET opus)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
find_package(nlohmann_json 3 CONFIG REQUIRED)
find_package(libwebsockets CONFIG REQUIRED)

add_library(facecast_encoder
  src/audio.cpp
  src/espeak_synth.cpp
  src/pocketsphinx_recognizer.cpp
  src/opus_audio_encoder.cpp
  src/mouth_estimator.cpp
  src/gcin_voice.cpp
  src/pinyin_alignment.cpp
  src/visemes.cpp
  src/dominance.cpp
  src/fitting.cpp
  src/training.cpp
  src/plot.cpp
  src/evaluation.cpp
  src/pipeline.cpp
  src/server.cpp
)
add_library(facecast::encoder ALIAS facecast_encoder)
target_include_directories(facecast_encoder PUBLIC include PRIVATE src /usr/include/stb)
target_include_directories(facecast_encoder SYSTEM PRIVATE ${POCKETSPHINX_EXISTING_INCLUDE_DIRS})
target_link_libraries(facecast_encoder
  PUBLIC facecast::codec facecast::formats
  PRIVATE ${POCKETSPHINX_LINK_LIBRARIES} PkgConfig::ESPEAK PkgConfig::SNDFILE PkgConfig::SOXR PkgConfig::OPUS PkgConfig::STB
          nlohmann_json::nlohmann_json websockets_shared)
# Where the shipped model data lives (dominance parameters, mouth estimator), for tools run from
# the build tree; installed copies would go beside the binaries.
target_compile_definitions(facecast_encoder PRIVATE FACECAST_ENCODER_DATA_DIR="${CMAKE_CURRENT_SOURCE_DIR}/data")

add_executable(facecast-encode tools/facecast_encode.cpp)
target_link_libraries(facecast-encode PRIVATE facecast::encoder facecast::cli)
add_executable(facecast-fit tools/facecast_fit.cpp)
target_link_libraries(facecast-fit PRIVATE facecast::encoder facecast::cli)
# Trains encoder/data/mouth-estimator.json (the acoustic mouth-class estimator).
find_package(Threads REQUIRED)
add_executable(facecast-train-mouth tools/facecast_train_mouth.cpp)
target_link_libraries(facecast-train-mouth PRIVATE facecast::encoder facecast::cli PkgConfig::ESPEAK Threads::Threads)
add_executable(facecast-serve tools/facecast_serve.cpp)
target_link_libraries(facecast-serve PRIVATE facecast::encoder facecast::cli)
add_executable(facecast-publish tools/facecast_publish.cpp)
target_link_libraries(facecast-publish PRIVATE facecast::encoder facecast::cli)
