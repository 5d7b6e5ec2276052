// tinygltf, compiled once for the project with Draco support (Debian's libtinygltf is built
// without it). Used by read_morph_target_mesh() (formats/src/gltf_import.cpp) to read glTF files
// of other tools; facecast's own heads are read and written without it.
//
// Images are not decoded (a head needs none; gltf_import.cpp installs a loader that skips them),
// so stb_image is not compiled here and nothing clashes with other users of stb.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_ENABLE_DRACO
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#define TINYGLTF_NO_EXTERNAL_IMAGE

#if defined(__GNUC__)
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wall"
#pragma GCC diagnostic ignored "-Wextra"
#endif
#include <tiny_gltf.h>
#if defined(__GNUC__)
#pragma GCC diagnostic pop
#endif
