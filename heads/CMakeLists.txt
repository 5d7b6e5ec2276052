# heads/: builds head assets: the project's procedural default head, heads from ARKit-named
# blendshapes (ICT-FaceKit, any glTF with such morph targets), the sample head of the tests and
# benchmarks, and facecast-head, which writes them as .glb. Depends on codec/ and formats/ (the
# tool also on formats' head writer); the player only reads what it makes.
add_library(facecast_heads
  src/default_head.cpp
  src/default_head_shape.cpp
  src/default_head_mesh.cpp
  src/default_head_fields.cpp
  src/blendshape_head.cpp
  src/blendshape_drawn_in.cpp
  src/ict_head.cpp
  src/gltf_blendshape_head.cpp
  src/sample_head.cpp
)
add_library(facecast::heads ALIAS facecast_heads)
target_include_directories(facecast_heads PUBLIC include PRIVATE src)
target_link_libraries(facecast_heads PUBLIC facecast::codec facecast::formats)
# The ICT-FaceKit builder reads .gz files (zlib).
find_package(ZLIB REQUIRED)
target_link_libraries(facecast_heads PRIVATE ZLIB::ZLIB)

add_executable(facecast-head tools/facecast_head.cpp)
target_link_libraries(facecast-head PRIVATE facecast::heads facecast::head_writer facecast::cli)
install(TARGETS facecast-head)

# The default head as a file, for the install (P/share/facecast/head.glb), facecast-play (which
# reads it when given no --head) and the web client.
add_custom_command(OUTPUT ${FACECAST_BUILD_DATA_DIR}/head.glb
  COMMAND facecast-head default -o ${FACECAST_BUILD_DATA_DIR}/head.glb
  DEPENDS facecast-head COMMENT "facecast-head default -> share/facecast/head.glb")
add_custom_target(facecast_default_head ALL DEPENDS ${FACECAST_BUILD_DATA_DIR}/head.glb)
install(FILES ${FACECAST_BUILD_DATA_DIR}/head.glb DESTINATION ${FACECAST_INSTALL_DATA_DIR})
