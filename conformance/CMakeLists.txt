# conformance/: a stream checker, a suite any decoder can run, fuzzing. Depends on codec/ and
# formats/.
find_package(nlohmann_json 3 CONFIG REQUIRED)
add_library(facecast_conformance
  src/checker.cpp
  src/suite.cpp
  src/sha256.cpp
  src/reference_model.cpp
)
add_library(facecast::conformance ALIAS facecast_conformance)
target_include_directories(facecast_conformance PUBLIC include PRIVATE src)
target_link_libraries(facecast_conformance PUBLIC facecast::codec facecast::formats PRIVATE nlohmann_json::nlohmann_json)

add_executable(facecast-conform tools/facecast_conform.cpp)
target_link_libraries(facecast-conform PRIVATE facecast::conformance facecast::cli)
install(TARGETS facecast-conform)
# The suite (conformance/testcases): facecast-conform run's default, found under the data folder
# (share/facecast/conformance; in the build tree a link to the source's cases).
file(CREATE_LINK ${CMAKE_CURRENT_SOURCE_DIR}/testcases ${FACECAST_BUILD_DATA_DIR}/conformance SYMBOLIC)
install(DIRECTORY testcases/ DESTINATION ${FACECAST_INSTALL_DATA_DIR}/conformance)

# Writes conformance/testcases (a developer tool: it uses the encoder library for Opus).
add_executable(facecast-make-testcases tools/make_testcases.cpp)
target_link_libraries(facecast-make-testcases PRIVATE facecast::conformance facecast::encoder facecast::cli nlohmann_json::nlohmann_json)
