# player/: decodes, deforms a Draco-compressed glTF head by the FAPs, renders it (window or
# headless) and plays the audio in sync. Depends on codec/, formats/ and live/ (rooms): it never
# links the recognizer or espeak-ng.
find_package(PkgConfig REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(glfw3 3 CONFIG REQUIRED)
pkg_check_modules(OPUSFILE REQUIRED IMPORTED_TARGET opusfile opus)
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
pkg_check_modules(PLAYER_STB REQUIRED IMPORTED_TARGET stb)

add_library(facecast_player
  src/default_head.cpp
  src/blendshape_head.cpp
  src/face_rig.cpp
  src/renderer.cpp
  src/gl_context.cpp
  src/audio_output.cpp
  src/media_source.cpp
  src/video_export.cpp
  src/live_source.cpp
  src/live_room.cpp
)
add_library(facecast::player ALIAS facecast_player)
target_include_directories(facecast_player PUBLIC include PRIVATE src)
target_link_libraries(facecast_player
  PUBLIC facecast::codec facecast::formats facecast::live
  PRIVATE OpenGL::OpenGL OpenGL::EGL glfw PkgConfig::OPUSFILE PkgConfig::ALSA PkgConfig::PLAYER_STB)
# The ICT-FaceKit builder reads .gz files (zlib).
find_package(ZLIB REQUIRED)
target_link_libraries(facecast_player PRIVATE ZLIB::ZLIB)

add_executable(facecast-head tools/facecast_head.cpp)
target_link_libraries(facecast-head PRIVATE facecast::player facecast::cli)
add_executable(facecast-play tools/facecast_play.cpp)
target_link_libraries(facecast-play PRIVATE facecast::player facecast::cli)
install(TARGETS facecast-head facecast-play)

# The default head as a file, for the install (P/share/facecast/head.glb) and the web client.
add_custom_command(OUTPUT ${FACECAST_BUILD_DATA_DIR}/head.glb
  COMMAND facecast-head default -o ${FACECAST_BUILD_DATA_DIR}/head.glb
  DEPENDS facecast-head COMMENT "facecast-head default -> share/facecast/head.glb")
add_custom_target(facecast_default_head ALL DEPENDS ${FACECAST_BUILD_DATA_DIR}/head.glb)
install(FILES ${FACECAST_BUILD_DATA_DIR}/head.glb DESTINATION ${FACECAST_INSTALL_DATA_DIR})
