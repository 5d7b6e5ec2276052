# formats/: files and containers. Depends on codec/.
add_library(facecast_formats
  src/fap_file.cpp
  src/fba_file.cpp
)
add_library(facecast::formats ALIAS facecast_formats)
target_include_directories(facecast_formats PUBLIC include PRIVATE src)
target_link_libraries(facecast_formats PUBLIC facecast::codec)

add_executable(facecast-fba tools/facecast_fba.cpp)
target_link_libraries(facecast-fba PRIVATE facecast::formats)
