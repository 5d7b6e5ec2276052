# formats/: files and containers. Depends on codec/.
find_package(PkgConfig REQUIRED)
pkg_check_modules(OGG REQUIRED IMPORTED_TARGET ogg)

add_library(facecast_formats
  src/fap_file.cpp
  src/fba_file.cpp
  src/ogg_container.cpp
)
add_library(facecast::formats ALIAS facecast_formats)
target_include_directories(facecast_formats PUBLIC include PRIVATE src)
target_link_libraries(facecast_formats PUBLIC facecast::codec PRIVATE PkgConfig::OGG)

add_executable(facecast-fba tools/facecast_fba.cpp)
target_link_libraries(facecast-fba PRIVATE facecast::formats)
