# encoder/: speech -> phones -> visemes -> FAPs (dominance model) -> FBA + Opus, and the live
# session a room of live/'s server runs. Depends on codec/, formats/ and live/ (the session
# interface).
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
pkg_check_modules(OPUS REQUIRED IMPORTED_TARGET opus)
pkg_check_modules(STB REQUIRED IMPORTED_TARGET stb)
find_package(nlohmann_json 3 CONFIG REQUIRED)

add_library(facecast_encoder
  src/espeak_synth.cpp
  src/pocketsphinx_recognizer.cpp
  src/pocketsphinx_support.cpp
  src/opus_audio_encoder.cpp
  src/mouth_estimator.cpp
  src/mouth_fusion.cpp
  src/gcin_voice.cpp
  src/pinyin_alignment.cpp
  src/visemes.cpp
  src/dominance.cpp
  src/fitting.cpp
  src/training.cpp
  src/plot.cpp
  src/evaluation.cpp
  src/prosody.cpp
  src/language_id.cpp
  src/word_dictionary.cpp
  src/face_error.cpp
  src/face_interpolation.cpp
  src/nonverbal.cpp
  src/pipeline.cpp
  src/live_session.cpp
)
add_library(facecast::encoder ALIAS facecast_encoder)
target_include_directories(facecast_encoder PUBLIC include PRIVATE src /usr/include/stb)
target_include_directories(facecast_encoder SYSTEM PRIVATE ${POCKETSPHINX_EXISTING_INCLUDE_DIRS})
target_link_libraries(facecast_encoder
  PUBLIC facecast::codec facecast::formats facecast::live
  PRIVATE ${POCKETSPHINX_LINK_LIBRARIES} PkgConfig::ESPEAK PkgConfig::OPUS PkgConfig::STB
          nlohmann_json::nlohmann_json)
# The shipped models (dominance parameters, the mouth estimator) go into the build tree's data
# folder, which mirrors the installed one (data_dir.hpp): found beside the executables at run
# time, never through a path compiled in. Copied at configure time, again whenever one changes.
file(GLOB FACECAST_MODEL_FILES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/data/*.json)
foreach(model IN LISTS FACECAST_MODEL_FILES)
  get_filename_component(name ${model} NAME)
  configure_file(${model} ${FACECAST_BUILD_DATA_DIR}/models/${name} COPYONLY)
endforeach()
install(FILES ${FACECAST_MODEL_FILES} DESTINATION ${FACECAST_INSTALL_DATA_DIR}/models)

# The English dictionary cut to the word model's words (english_word_dictionary()), made from the
# Debian files the build finds, into the data folder, and installed with the models.
add_executable(facecast-word-dictionary tools/facecast_word_dictionary.cpp)
target_include_directories(facecast-word-dictionary SYSTEM PRIVATE ${POCKETSPHINX_EXISTING_INCLUDE_DIRS})
target_link_libraries(facecast-word-dictionary PRIVATE facecast::encoder facecast::cli
  ${POCKETSPHINX_LINK_LIBRARIES})
set(FACECAST_WORD_DICTIONARY ${FACECAST_BUILD_DATA_DIR}/models/en-us-words.dict)
add_custom_command(OUTPUT ${FACECAST_WORD_DICTIONARY}
  COMMAND facecast-word-dictionary ${FACECAST_WORD_DICTIONARY}
  DEPENDS facecast-word-dictionary /usr/share/pocketsphinx/model/en-us/en-us.lm.bin
          /usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict
  COMMENT "Cutting the English dictionary to the word model's words")
add_custom_target(facecast_word_dictionary ALL DEPENDS ${FACECAST_WORD_DICTIONARY})
install(FILES ${FACECAST_WORD_DICTIONARY} DESTINATION ${FACECAST_INSTALL_DATA_DIR}/models)

add_executable(facecast-encode tools/facecast_encode.cpp)
add_dependencies(facecast-encode facecast_word_dictionary)
target_link_libraries(facecast-encode PRIVATE facecast::encoder facecast::cli)
add_executable(facecast-fit tools/facecast_fit.cpp)
target_link_libraries(facecast-fit PRIVATE facecast::encoder facecast::cli)
# Trains encoder/data/mouth-estimator.json (the acoustic mouth-class estimator).
find_package(Threads REQUIRED)
add_executable(facecast-train-mouth tools/facecast_train_mouth.cpp tools/train_mouth_corpus.cpp
  tools/train_mouth_model.cpp)
target_link_libraries(facecast-train-mouth PRIVATE facecast::encoder facecast::cli PkgConfig::ESPEAK Threads::Threads)
add_executable(facecast-serve tools/facecast_serve.cpp)
target_link_libraries(facecast-serve PRIVATE facecast::encoder facecast::live facecast::cli)
install(TARGETS facecast-encode facecast-fit facecast-train-mouth facecast-serve)
