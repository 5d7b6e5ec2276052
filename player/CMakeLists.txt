# player/: decodes, deforms a Draco-compressed glTF head by the FAPs, renders it (window or
# headless) and plays the audio in sync. Depends on codec/, formats/ and live/ (rooms): it never
# links the recognizer or espeak-ng, and it reads heads (formats' reader) but never builds or
# writes them (heads/).
find_package(PkgConfig REQUIRED)
find_package(OpenGL REQUIRED COMPONENTS OpenGL EGL)
find_package(glfw3 3 CONFIG REQUIRED)
pkg_check_modules(OPUSFILE REQUIRED IMPORTED_TARGET opusfile opus)
pkg_check_modules(ALSA REQUIRED IMPORTED_TARGET alsa)
pkg_check_modules(PLAYER_STB REQUIRED IMPORTED_TARGET stb)

add_library(facecast_player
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
# The face's fragment shader is one file for the native renderer and the web viewer
# (web/build.sh copies it): embedded here as a string, configured again when it changes.
set(FACECAST_FACE_SHADING_FILE ${CMAKE_CURRENT_SOURCE_DIR}/src/face_shading.frag)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${FACECAST_FACE_SHADING_FILE})
file(READ ${FACECAST_FACE_SHADING_FILE} FACECAST_FACE_SHADING)
configure_file(src/face_shading_source.hpp.in generated/face_shading_source.hpp @ONLY)
target_include_directories(facecast_player PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/generated)
target_link_libraries(facecast_player
  PUBLIC facecast::codec facecast::formats facecast::live
  PRIVATE OpenGL::OpenGL OpenGL::EGL glfw PkgConfig::OPUSFILE PkgConfig::ALSA PkgConfig::PLAYER_STB)
add_executable(facecast-play tools/facecast_play.cpp)
target_link_libraries(facecast-play PRIVATE facecast::player facecast::cli)
install(TARGETS facecast-play)
# facecast-play without --head reads the data folder's head.glb, which heads/ makes: built
# before it (an order only; the player links nothing of heads/).
add_dependencies(facecast-play facecast_default_head)
