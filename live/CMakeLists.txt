# live/: carries streams: the WebSocket server (rooms, queues, tokens, TLS; each room's encoding
# session comes through room_session.hpp's interface) and the one client every tool uses, with
# its URL parser, and the cluster link (Redis, hiredis). Depends on formats/ (the wire format),
# libwebsockets and hiredis, never on encoder/.
find_package(libwebsockets CONFIG REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(HIREDIS REQUIRED IMPORTED_TARGET hiredis)

add_library(facecast_live
  src/client.cpp
  src/cluster_message.cpp
  src/lws_log.cpp
  src/pace.cpp
  src/redis_cluster.cpp
  src/room_session.cpp
  src/server.cpp
  src/server_cluster.cpp
  src/url.cpp
)
add_library(facecast::live ALIAS facecast_live)
target_include_directories(facecast_live PUBLIC include PRIVATE src)
target_link_libraries(facecast_live PUBLIC facecast::codec facecast::formats PRIVATE websockets_shared PkgConfig::HIREDIS)
# The cluster link's JSON (GET /cluster).
target_include_directories(facecast_live SYSTEM PRIVATE /usr/include/nlohmann)

add_executable(facecast-publish tools/facecast_publish.cpp)
# The publisher reads a sound file and speaks the protocol: live/ and formats/, not the encoder
# (tests/tools/publish_links_test.sh checks it links neither PocketSphinx nor espeak-ng).
target_link_libraries(facecast-publish PRIVATE facecast::live facecast::formats facecast::cli)
install(TARGETS facecast-publish)
