# formats/: files and containers, sound files included. Depends on codec/. Two libraries:
# facecast::formats reads (and links only Draco's decoder), facecast::head_writer writes heads,
# the one part that uses Draco's encoder, so that what only reads heads (the player) links no
# encoder.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OGG REQUIRED IMPORTED_TARGET ogg)
pkg_check_modules(FORMATS_OPUS REQUIRED IMPORTED_TARGET opus)
# Sound files (audio.hpp): libsndfile reads them, libsoxr resamples.
pkg_check_modules(FORMATS_SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(FORMATS_SOXR REQUIRED IMPORTED_TARGET soxr)

find_package(draco CONFIG REQUIRED)

add_library(facecast_formats
  src/audio.cpp
  src/data_dir.cpp
  src/fap_file.cpp
  src/fba_file.cpp
  src/input_file.cpp
  src/ogg_container.cpp
  src/ogg_writer.cpp
  src/ogg_reader.cpp
  src/opus_decoder.cpp
  src/head.cpp
  src/head_glb.cpp
  src/head_reader.cpp
  src/gltf_import.cpp
  src/tiny_gltf_impl.cpp
  src/wire.cpp
)
add_library(facecast::formats ALIAS facecast_formats)
target_include_directories(facecast_formats PUBLIC include PRIVATE src)
target_link_libraries(facecast_formats PUBLIC facecast::codec PRIVATE PkgConfig::OGG PkgConfig::FORMATS_OPUS PkgConfig::FORMATS_SNDFILE
          PkgConfig::FORMATS_SOXR draco::draco)
# Debian's libtinygltf is built without Draco: tiny_gltf.h is compiled here, in one file, with
# TINYGLTF_ENABLE_DRACO.
target_include_directories(facecast_formats SYSTEM PRIVATE /usr/include/stb /usr/include/nlohmann)

add_library(facecast_head_writer src/head_writer.cpp)
add_library(facecast::head_writer ALIAS facecast_head_writer)
target_include_directories(facecast_head_writer PRIVATE src)
target_link_libraries(facecast_head_writer PUBLIC facecast::formats PRIVATE draco::draco)
target_include_directories(facecast_head_writer SYSTEM PRIVATE /usr/include/nlohmann)

add_executable(facecast-fba tools/facecast_fba.cpp)
target_link_libraries(facecast-fba PRIVATE facecast::formats facecast::cli)
install(TARGETS facecast-fba)
