// live/'s cluster link (live/cluster.hpp, docs/cluster.md): the broker's URL and the envelope
// the nodes exchange.
#include <catch2/catch.hpp>
#include <string>

#include "facecast/live/cluster.hpp"

using namespace facecast;

TEST_CASE("cluster: the broker's URL and the envelope", "[cluster]") {
    const live::RedisAddress a = live::parse_redis_url("redis://127.0.0.1:6380/2");
    CHECK(a.host == "127.0.0.1");
    CHECK(a.port == 6380);
    CHECK(a.db == 2);
    CHECK(live::parse_redis_url("redis://[::1]").port == 6379);
    CHECK(live::parse_redis_url("redis://cache.local/").db == 0);
    CHECK_THROWS_WITH(live::parse_redis_url("http://x"), Catch::Contains("redis://"));
    CHECK_THROWS_WITH(live::parse_redis_url("redis://h:99999"), Catch::Contains("port"));
    CHECK_THROWS_WITH(live::parse_redis_url("redis://h:1/x"), Catch::Contains("database"));
    CHECK_THROWS(live::parse_redis_url("redis://:1"));

    live::ClusterMessage m;
    m.instance = "0123456789abcdef";
    m.stream = 3;
    m.seq = 77;
    m.mono = 123456789;
    m.binary = m.media = m.face = m.intra = true;
    m.wire = std::string("\x02\x01", 2) + std::string(20, 'x');
    const std::string e = live::encode_cluster_message(m);
    const live::ClusterMessage d = live::decode_cluster_message(e);
    CHECK(d.instance == m.instance);
    CHECK(d.stream == 3);
    CHECK(d.seq == 77);
    CHECK(d.mono == m.mono);
    CHECK((d.binary && d.media && d.face && d.intra && !d.state_only));
    CHECK(d.wire == m.wire);
    CHECK_THROWS_WITH(live::decode_cluster_message(e.substr(0, 10)), Catch::Contains("byte"));
    CHECK_THROWS_WITH(live::decode_cluster_message("XY" + e.substr(2)),
                      Catch::Contains("not a facecast"));
}
