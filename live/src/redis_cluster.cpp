// The cluster link through Redis (cluster.hpp; names, contents and expiry times in
// docs/cluster.md). Two hiredis connections, each owned by one thread: the command thread runs
// what the service thread queues (leases, publishing, the late-join key, intra requests, the
// node's load) pipelined, and renews what must be renewed; the subscriber thread holds the
// subscriptions (watched rooms, intra requests for leased rooms) and turns what comes into
// events. A hiredis context is not thread-safe: neither is ever touched by another thread.
#include <hiredis/hiredis.h>
#include <poll.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <map>
#include <mutex>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <thread>
#include <utility>

#include "facecast/formats/wire.hpp"
#include "facecast/live/cluster.hpp"

namespace facecast::live {

namespace {

namespace wire = formats::wire;
using nlohmann::json;
using SteadyClock = std::chrono::steady_clock;

// Takes the lease when it is free or already this node's; answers {1, the late key's header}
// or {0, the holder}.
constexpr const char* kAcquire = R"lua(
local v = redis.call('GET', KEYS[1])
if v and v ~= ARGV[1] then return {0, v} end
redis.call('SET', KEYS[1], ARGV[1], 'PX', ARGV[2])
return {1, redis.call('LINDEX', KEYS[2], 0)}
)lua";
// Renews this node's lease, takes it again when it has lapsed (the broker restarted), and
// answers the holder when another node has it.
constexpr const char* kRenew = R"lua(
local v = redis.call('GET', KEYS[1])
if v == ARGV[1] then redis.call('PEXPIRE', KEYS[1], ARGV[2]) return 1 end
if not v then redis.call('SET', KEYS[1], ARGV[1], 'PX', ARGV[2]) return 2 end
return v
)lua";
constexpr const char* kRelease = R"lua(
if redis.call('GET', KEYS[1]) == ARGV[1] then return redis.call('DEL', KEYS[1]) end
return 0
)lua";
// Writes this node's load, lists it among the nodes until it lapses, forgets the lapsed ones and
// answers every live node's load.
constexpr const char* kReport = R"lua(
redis.call('SET', KEYS[1], ARGV[1], 'PX', ARGV[2])
redis.call('ZADD', KEYS[2], ARGV[3], ARGV[4])
redis.call('ZREMRANGEBYSCORE', KEYS[2], '-inf', ARGV[5])
local out = {}
for _, n in ipairs(redis.call('ZRANGE', KEYS[2], 0, -1)) do
  local v = redis.call('GET', ARGV[6] .. n)
  if v then out[#out + 1] = v end
end
return out
)lua";

constexpr std::size_t kMaxLateEntries = 4096;

ClusterEvent event(ClusterEvent::Kind k) {
    ClusterEvent e;
    e.kind = k;
    return e;
}

timeval to_timeval(double seconds) {
    timeval tv{};
    tv.tv_sec = static_cast<time_t>(seconds);
    tv.tv_usec = static_cast<suseconds_t>((seconds - static_cast<double>(tv.tv_sec)) * 1e6);
    return tv;
}

std::string ms(double seconds) {
    return std::to_string(std::max<long long>(1, static_cast<long long>(seconds * 1000)));
}

long long unix_ms() {
    return std::chrono::duration_cast<std::chrono::milliseconds>(
               std::chrono::system_clock::now().time_since_epoch())
        .count();
}

std::string default_node_name() {
    char host[256] = {};
    if (gethostname(host, sizeof host - 1) != 0) std::strcpy(host, "node");
    return std::string(host) + "-" + std::to_string(getpid());
}

struct ReplyDeleter {
    void operator()(redisReply* r) const {
        if (r) freeReplyObject(r);
    }
};
using Reply = std::unique_ptr<redisReply, ReplyDeleter>;

struct ContextDeleter {
    void operator()(redisContext* c) const {
        if (c) redisFree(c);
    }
};
using Context = std::unique_ptr<redisContext, ContextDeleter>;

std::string reply_string(const redisReply* r) {
    if (r && (r->type == REDIS_REPLY_STRING || r->type == REDIS_REPLY_STATUS ||
              r->type == REDIS_REPLY_ERROR))
        return std::string(r->str, r->len);
    return {};
}

class RedisCluster final : public Cluster {
  public:
    RedisCluster(const ClusterOptions& o, std::string instance,
                 std::function<void(const std::string&)> log)
        : opt_(o),
          addr_(parse_redis_url(o.url)),
          instance_(std::move(instance)),
          log_(std::move(log)) {
        if (!(opt_.lease_seconds >= 0.1) || !(opt_.state_seconds > 0) || !(opt_.node_seconds > 1) ||
            !(opt_.connect_timeout_seconds > 0) || opt_.max_pending_bytes < 65536)
            throw std::invalid_argument(
                "bad cluster settings (lease at least 0.1 s, node key more than 1 s)");
        node_ = opt_.node.empty() ? default_node_name() : opt_.node;
        if (node_.size() > 64 || node_.find_first_of(" \t\r\n") != std::string::npos)
            throw std::invalid_argument("cluster node name '" + node_ +
                                        "': at most 64 characters, no spaces");
        lease_value_ = node_ + " " + instance_;
        prefix_ = "facecast:" + std::to_string(addr_.db) + ":";
        if (pipe(wake_pipe_) != 0) throw std::runtime_error("cluster link: pipe() failed");
    }

    ~RedisCluster() override {
        {
            std::lock_guard lock(job_mu_);
            stopping_ = true;
        }
        job_cv_.notify_all();
        poke_subscriber();
        if (cmd_thread_.joinable()) cmd_thread_.join();
        if (sub_thread_.joinable()) sub_thread_.join();
        ::close(wake_pipe_[0]);
        ::close(wake_pipe_[1]);
    }

    void start(std::function<void()> wake) override {
        wake_ = std::move(wake);
        cmd_thread_ = std::thread([this] { command_loop(); });
        sub_thread_ = std::thread([this] { subscriber_loop(); });
    }

    std::vector<ClusterEvent> take() override {
        std::lock_guard lock(ev_mu_);
        std::vector<ClusterEvent> out;
        out.swap(events_);
        event_bytes_ = 0;
        return out;
    }

    const std::string& node() const override { return node_; }

    void request_lease(const std::string& room, std::uint64_t ticket) override {
        Job j;
        j.kind = Job::Lease;
        j.room = room;
        j.ticket = ticket;
        queue(std::move(j));
    }
    void release_lease(const std::string& room) override {
        Job j;
        j.kind = Job::Release;
        j.room = room;
        queue(std::move(j));
    }
    void publish(const std::string& room, const ClusterMessage& header, OutPtr msg) override {
        Job j;
        j.kind = Job::Publish;
        j.room = room;
        j.header = header;
        j.bytes = msg ? msg->size() : header.wire.size();
        j.msg = std::move(msg);
        queue(std::move(j));
    }
    void watch(const std::string& room) override {
        {
            std::lock_guard lock(sub_mu_);
            want_rooms_.insert(room);
        }
        poke_subscriber();
    }
    void unwatch(const std::string& room) override {
        {
            std::lock_guard lock(sub_mu_);
            want_rooms_.erase(room);
        }
        poke_subscriber();
    }
    void request_intra(const std::string& room) override {
        Job j;
        j.kind = Job::Intra;
        j.room = room;
        queue(std::move(j));
    }
    void report(NodeLoad load) override {
        std::lock_guard lock(job_mu_);
        load_ = std::move(load);
        have_load_ = true;
    }
    std::string cluster_json() const override {
        std::lock_guard lock(view_mu_);
        return view_json_;
    }

  private:
    struct Job {
        enum Kind { Lease, Release, Publish, Intra, Fetch } kind = Publish;
        std::string room;
        std::uint64_t ticket = 0;
        ClusterMessage header;
        OutPtr msg;
        std::size_t bytes = 0;
    };
    struct Leased {
        std::string header;      // the room's last state message, as stored
        bool late_open = false;  // the late key holds an intra plane: media since are appended
    };

    std::string lease_key(const std::string& room) const {
        return "facecast:room:" + room + ":lease";
    }
    std::string late_key(const std::string& room) const {
        return "facecast:room:" + room + ":late";
    }
    std::string room_channel(const std::string& room) const { return prefix_ + "room:" + room; }
    std::string intra_channel(const std::string& room) const { return prefix_ + "intra:" + room; }

    void log(const std::string& s) const {
        if (log_) log_("cluster: " + s);
    }

    void emit(ClusterEvent e) {
        {
            std::lock_guard lock(ev_mu_);
            if (e.kind == ClusterEvent::Kind::Message) {
                if (event_bytes_ + e.message.wire.size() > opt_.max_pending_bytes) {
                    ++dropped_in_;
                    return;  // the receiver sees the gap in the sequence
                }
                event_bytes_ += e.message.wire.size();
            }
            events_.push_back(std::move(e));
        }
        if (wake_) wake_();
    }

    void queue(Job j) {
        {
            std::lock_guard lock(job_mu_);
            if (j.kind == Job::Publish || j.kind == Job::Intra) {
                // Nothing waits for a broker that is away, and never more than the limit.
                if (!cmd_up_ || job_bytes_ + j.bytes > opt_.max_pending_bytes) {
                    ++dropped_out_;
                    return;
                }
                job_bytes_ += j.bytes;
            }
            jobs_.push_back(std::move(j));
        }
        job_cv_.notify_one();
    }

    void poke_subscriber() {
        const char b = 1;
        [[maybe_unused]] const auto n = write(wake_pipe_[1], &b, 1);
    }

    Context connect(const char* which) {
        Context c(redisConnectWithTimeout(addr_.host.c_str(), addr_.port,
                                          to_timeval(opt_.connect_timeout_seconds)));
        if (!c || c->err) {
            std::string why = c ? c->errstr : "out of memory";
            const std::string key = std::string(which) + why;
            if (key != last_connect_error_[which[0] == 'c']) {
                last_connect_error_[which[0] == 'c'] = key;
                log(std::string(which) + " connection to " + addr_.host + ":" +
                    std::to_string(addr_.port) + " failed: " + why + " (retrying)");
            }
            return nullptr;
        }
        last_connect_error_[which[0] == 'c'].clear();
        redisSetTimeout(c.get(), to_timeval(opt_.connect_timeout_seconds));
        redisEnableKeepAlive(c.get());
        if (addr_.db != 0) {
            Reply r(static_cast<redisReply*>(redisCommand(c.get(), "SELECT %d", addr_.db)));
            if (!r || r->type == REDIS_REPLY_ERROR) {
                log("SELECT " + std::to_string(addr_.db) +
                    " failed: " + (r ? reply_string(r.get()) : std::string(c->errstr)));
                return nullptr;
            }
        }
        log(std::string(which) + " connection to " + addr_.host + ":" + std::to_string(addr_.port) +
            " up");
        return c;
    }

    // ---- the command thread ----

    using Handler = std::function<void(const redisReply*)>;  // nullptr: the command failed

    void append(redisContext* c, std::vector<Handler>& pending,
                const std::vector<std::string>& args, Handler h = {}) {
        std::vector<const char*> argv;
        std::vector<std::size_t> lens;
        for (const auto& a : args) {
            argv.push_back(a.data());
            lens.push_back(a.size());
        }
        if (redisAppendCommandArgv(c, static_cast<int>(args.size()), argv.data(), lens.data()) !=
            REDIS_OK) {
            if (h) h(nullptr);
            return;
        }
        pending.push_back(std::move(h));
    }

    // Reads every pending reply; false when the connection broke (the rest are told so).
    bool flush(Context& c, std::vector<Handler>& pending) {
        bool ok = true;
        for (auto& h : pending) {
            redisReply* raw = nullptr;
            if (ok && redisGetReply(c.get(), reinterpret_cast<void**>(&raw)) != REDIS_OK) {
                log(std::string("command connection lost: ") + c->errstr);
                ok = false;
            }
            Reply r(raw);
            if (ok && r && r->type == REDIS_REPLY_ERROR)
                log("broker answered an error: " + reply_string(r.get()));
            if (h) h(ok ? r.get() : nullptr);
        }
        pending.clear();
        return ok;
    }

    void run_job(redisContext* c, std::vector<Handler>& pending, Job& j) {
        switch (j.kind) {
            case Job::Lease: {
                const std::string room = j.room;
                const std::uint64_t ticket = j.ticket;
                append(
                    c, pending,
                    {"EVAL", kAcquire, "2", lease_key(room), late_key(room), lease_value_,
                     ms(opt_.lease_seconds)},
                    [this, room, ticket](const redisReply* r) { lease_answer(room, ticket, r); });
                break;
            }
            case Job::Release:
                if (leased_.erase(j.room)) {
                    set_intra_subscription(j.room, false);
                    append(c, pending, {"EVAL", kRelease, "1", lease_key(j.room), lease_value_});
                }
                break;
            case Job::Publish:
                publish_now(c, pending, j);
                break;
            case Job::Intra:
                append(c, pending, {"PUBLISH", intra_channel(j.room), node_});
                break;
            case Job::Fetch: {
                const std::string room = j.room;
                append(c, pending, {"LRANGE", late_key(room), "0", "-1"},
                       [this, room](const redisReply* r) { late_answer(room, r); });
                break;
            }
        }
    }

    void lease_answer(const std::string& room, std::uint64_t ticket, const redisReply* r) {
        ClusterEvent e;
        e.kind = ClusterEvent::Kind::Lease;
        e.room = room;
        e.ticket = ticket;
        if (!r) {
            e.unreachable = true;
            e.holder = "the cluster's broker is unreachable";
        } else if (r->type == REDIS_REPLY_ARRAY && r->elements == 2 &&
                   r->element[0]->type == REDIS_REPLY_INTEGER) {
            e.granted = r->element[0]->integer == 1;
            if (e.granted) {
                leased_.try_emplace(room);
                set_intra_subscription(room, true);
                if (r->element[1]->type == REDIS_REPLY_STRING) {
                    try {
                        const ClusterMessage h =
                            decode_cluster_message(reply_string(r->element[1]));
                        if (!h.binary) {
                            const wire::Control c =
                                wire::parse_control(h.wire, wire::Sender::Server);
                            if (const auto* p = std::get_if<wire::PublisherMessage>(&c))
                                e.last_session = p->session;
                        }
                    } catch (const std::exception& ex) {
                        log("room " + room + ": late-join key: " + ex.what());
                    }
                }
            } else {
                const std::string v = reply_string(r->element[1]);
                e.holder = v.substr(0, v.find(' '));
            }
        } else {
            e.unreachable = true;
            e.holder = "the cluster's broker answered " + reply_string(r);
        }
        emit(std::move(e));
    }

    void late_answer(const std::string& room, const redisReply* r) {
        if (!r) {  // the connection broke: once it is back, again
            Job j;
            j.kind = Job::Fetch;
            j.room = room;
            std::lock_guard lock(job_mu_);
            retry_.push_back(std::move(j));
            return;
        }
        {
            std::lock_guard lock(sub_mu_);
            if (!want_rooms_.count(room)) return;
        }
        ClusterEvent e;
        e.kind = ClusterEvent::Kind::Watching;
        e.room = room;
        if (r->type == REDIS_REPLY_ARRAY) {
            for (std::size_t i = 0; i < r->elements; ++i) {
                try {
                    e.late.push_back(decode_cluster_message(reply_string(r->element[i])));
                } catch (const std::exception& ex) {
                    log("room " + room + ": late-join key, entry " + std::to_string(i) + ": " +
                        ex.what());
                    e.late.clear();
                    break;
                }
            }
        }
        emit(std::move(e));
    }

    void publish_now(redisContext* c, std::vector<Handler>& pending, const Job& j) {
        ClusterMessage m = j.header;
        if (j.msg)
            m.wire.assign(reinterpret_cast<const char*>(j.msg->buf.data() + message_headroom()),
                          j.msg->size());
        const std::string env = encode_cluster_message(m);
        append(c, pending, {"PUBLISH", room_channel(j.room), env});
        auto it = leased_.find(j.room);
        if (it == leased_.end()) return;
        Leased& l = it->second;
        const std::string key = late_key(j.room);
        const bool state = m.state_only || (j.msg && j.msg->state);
        if (state || (m.media && m.face && m.intra)) {
            // The key starts again: the room's state, then (from an intra plane) the media.
            if (state) {
                l.header = env;
                l.late_open = false;
            } else {
                l.late_open = true;
            }
            append(c, pending, {"MULTI"});
            append(c, pending, {"DEL", key});
            if (!l.header.empty()) append(c, pending, {"RPUSH", key, l.header});
            if (!state) append(c, pending, {"RPUSH", key, env});
            append(c, pending, {"PEXPIRE", key, ms(opt_.state_seconds)});
            append(c, pending, {"EXEC"});
        } else if (m.media && l.late_open) {
            append(c, pending, {"RPUSH", key, env});
        }
    }

    void renew(redisContext* c, std::vector<Handler>& pending) {
        for (auto& [room, l] : leased_) {
            const std::string r = room;
            append(c, pending,
                   {"EVAL", kRenew, "1", lease_key(room), lease_value_, ms(opt_.lease_seconds)},
                   [this, r](const redisReply* rep) {
                       if (!rep) return;
                       if (rep->type == REDIS_REPLY_INTEGER && rep->integer == 2)
                           log("room " + r + ": the lease had lapsed: taken again");
                       if (rep->type == REDIS_REPLY_STRING) {
                           ClusterEvent e;
                           e.kind = ClusterEvent::Kind::LeaseLost;
                           e.room = r;
                           const std::string v = reply_string(rep);
                           e.holder = v.substr(0, v.find(' '));
                           emit(std::move(e));
                       }
                   });
            append(c, pending, {"PEXPIRE", late_key(room), ms(opt_.state_seconds)});
            append(c, pending, {"LTRIM", late_key(room), "0", std::to_string(kMaxLateEntries - 1)});
        }
    }

    double process_cpu_seconds() const {
        rusage u{};
        getrusage(RUSAGE_SELF, &u);
        return static_cast<double>(u.ru_utime.tv_sec + u.ru_stime.tv_sec) +
               static_cast<double>(u.ru_utime.tv_usec + u.ru_stime.tv_usec) * 1e-6;
    }

    void report_now(redisContext* c, std::vector<Handler>& pending, NodeLoad load) {
        const auto now = SteadyClock::now();
        const double cpu = process_cpu_seconds();
        if (last_cpu_time_ != SteadyClock::time_point{}) {
            const double wall = std::chrono::duration<double>(now - last_cpu_time_).count();
            if (wall > 0) load.cpu = (cpu - last_cpu_) / wall;
        }
        last_cpu_ = cpu;
        last_cpu_time_ = now;
        json rooms = json::array();
        for (const auto& r : load.rooms)
            rooms.push_back({{"name", r.name}, {"viewers", r.viewers}, {"publisher", r.publisher}});
        const json j = {{"node", node_},       {"instance", instance_},   {"address", load.address},
                        {"rooms", rooms},      {"viewers", load.viewers}, {"cpu", load.cpu},
                        {"time_ms", unix_ms()}};
        const long long t = unix_ms();
        append(c, pending,
               {"EVAL", kReport, "2", "facecast:node:" + node_, "facecast:nodes", j.dump(),
                ms(opt_.node_seconds),
                std::to_string(t + static_cast<long long>(opt_.node_seconds * 1000)), node_,
                std::to_string(t), "facecast:node:"},
               [this](const redisReply* r) { view_answer(r); });
    }

    // Which watched rooms have no lease (their publishing node died, or they have no publisher).
    void check_leases(redisContext* c, std::vector<Handler>& pending) {
        std::vector<std::string> rooms;
        {
            std::lock_guard lock(sub_mu_);
            rooms.assign(want_rooms_.begin(), want_rooms_.end());
        }
        for (const std::string& room : rooms)
            append(c, pending, {"EXISTS", lease_key(room)}, [this, room](const redisReply* r) {
                if (r && r->type == REDIS_REPLY_INTEGER && r->integer == 0) {
                    ClusterEvent e;
                    e.kind = ClusterEvent::Kind::Unleased;
                    e.room = room;
                    emit(std::move(e));
                }
            });
    }

    void view_answer(const redisReply* r) {
        if (!r || r->type != REDIS_REPLY_ARRAY) return;
        json nodes = json::array();
        json rooms = json::object();
        for (std::size_t i = 0; i < r->elements; ++i) {
            const json n = json::parse(reply_string(r->element[i]), nullptr, false);
            if (n.is_discarded() || !n.is_object()) continue;
            nodes.push_back(n);
            if (!n.contains("rooms") || !n["rooms"].is_array()) continue;
            for (const json& room : n["rooms"]) {
                if (!room.is_object() || !room.contains("name") || !room["name"].is_string())
                    continue;
                json& e = rooms[room["name"].get<std::string>()];
                if (e.is_null())
                    e = {{"publisher", nullptr}, {"viewers", 0}, {"nodes", json::object()}};
                const std::size_t v = room.value("viewers", std::size_t{0});
                e["viewers"] = e["viewers"].get<std::size_t>() + v;
                e["nodes"][n.value("node", std::string("?"))] = v;
                if (room.value("publisher", false))
                    e["publisher"] = n.value("node", std::string("?"));
            }
        }
        const json view = {{"node", node_}, {"nodes", nodes}, {"rooms", rooms}};
        std::lock_guard lock(view_mu_);
        view_json_ = view.dump();
    }

    void fail_jobs(std::deque<Job>& batch) {
        for (Job& j : batch) {
            if (j.kind == Job::Lease) lease_answer(j.room, j.ticket, nullptr);
            if (j.kind == Job::Fetch) {  // once the broker is back
                std::lock_guard lock(job_mu_);
                retry_.push_back(std::move(j));
            }
        }
        batch.clear();
    }

    void command_loop() {
        Context c;
        const auto renew_every = std::chrono::duration<double>(opt_.lease_seconds / 4);
        const auto report_every = std::chrono::seconds(1);
        auto next_renew = SteadyClock::now();
        auto next_report = SteadyClock::now();
        std::vector<Handler> pending;
        while (true) {
            std::deque<Job> batch;
            std::optional<NodeLoad> load;
            {
                std::unique_lock lock(job_mu_);
                const auto until = std::min(next_renew, next_report);
                job_cv_.wait_until(lock, until, [&] { return stopping_ || !jobs_.empty(); });
                if (stopping_) break;
                if (c) {
                    for (Job& j : retry_) jobs_.push_front(std::move(j));
                    retry_.clear();
                }
                batch.swap(jobs_);
                job_bytes_ = 0;
                if (have_load_ && SteadyClock::now() >= next_report) load = load_;
            }
            if (!c) {
                c = connect("command");
                {
                    std::lock_guard lock(job_mu_);
                    cmd_up_ = c != nullptr;
                }
                if (!c) {
                    fail_jobs(batch);
                    std::unique_lock lock(job_mu_);
                    job_cv_.wait_for(lock, std::chrono::milliseconds(200),
                                     [&] { return stopping_; });
                    continue;
                }
            }
            for (Job& j : batch) run_job(c.get(), pending, j);
            const auto now = SteadyClock::now();
            if (now >= next_renew) {
                renew(c.get(), pending);
                next_renew = now + std::chrono::duration_cast<SteadyClock::duration>(renew_every);
            }
            if (now >= next_report) {
                if (load) report_now(c.get(), pending, std::move(*load));
                check_leases(c.get(), pending);
                next_report = now + report_every;
            }
            if (!flush(c, pending)) {
                c.reset();
                std::lock_guard lock(job_mu_);
                cmd_up_ = false;
            }
        }
        // Leaving: the leases go at once, rather than when they lapse.
        if (c) {
            for (auto& [room, l] : leased_)
                append(c.get(), pending, {"EVAL", kRelease, "1", lease_key(room), lease_value_});
            flush(c, pending);
        }
    }

    // ---- the subscriber thread ----

    void set_intra_subscription(const std::string& room, bool on) {
        {
            std::lock_guard lock(sub_mu_);
            if (on)
                want_intra_.insert(room);
            else
                want_intra_.erase(room);
        }
        poke_subscriber();
    }

    void on_push(const redisReply* r) {
        if (!r || r->type != REDIS_REPLY_ARRAY || r->elements < 3) return;
        const std::string kind = reply_string(r->element[0]);
        const std::string channel = reply_string(r->element[1]);
        const std::string rooms = prefix_ + "room:", intras = prefix_ + "intra:";
        const bool is_room = channel.rfind(rooms, 0) == 0;
        const bool is_intra = channel.rfind(intras, 0) == 0;
        const std::string room = is_room    ? channel.substr(rooms.size())
                                 : is_intra ? channel.substr(intras.size())
                                            : "";
        if (room.empty()) return;
        if (kind == "subscribe" && is_room) {
            Job j;
            j.kind = Job::Fetch;
            j.room = room;
            {
                std::lock_guard lock(job_mu_);
                jobs_.push_back(std::move(j));
            }
            job_cv_.notify_one();
        } else if (kind == "message" && is_room) {
            ClusterEvent e;
            e.kind = ClusterEvent::Kind::Message;
            e.room = room;
            try {
                e.message = decode_cluster_message(reply_string(r->element[2]));
            } catch (const std::exception& ex) {
                log("room " + room + ": " + ex.what() + " (dropped)");
                return;
            }
            emit(std::move(e));
        } else if (kind == "message" && is_intra) {
            ClusterEvent e;
            e.kind = ClusterEvent::Kind::Intra;
            e.room = room;
            emit(std::move(e));
        }
    }

    void subscriber_loop() {
        Context s;
        std::set<std::string> have;
        bool down = true;  // until the first connection: Up then
        while (true) {
            {
                std::lock_guard lock(job_mu_);
                if (stopping_) break;
            }
            if (!s) {
                s = connect("subscriber");
                if (!s) {
                    if (!down) {
                        down = true;
                        emit(event(ClusterEvent::Kind::Down));
                    }
                    pollfd p{wake_pipe_[0], POLLIN, 0};
                    if (poll(&p, 1, 200) > 0) drain_pipe();
                    continue;
                }
                have.clear();
                if (down) {
                    down = false;
                    emit(event(ClusterEvent::Kind::Up));
                }
            }
            std::set<std::string> want;
            {
                std::lock_guard lock(sub_mu_);
                for (const auto& r : want_rooms_) want.insert(room_channel(r));
                for (const auto& r : want_intra_) want.insert(intra_channel(r));
            }
            bool ok = true;
            for (const auto& ch : want)
                if (!have.count(ch)) {
                    const char* argv[] = {"SUBSCRIBE", ch.c_str()};
                    const std::size_t lens[] = {9, ch.size()};
                    ok = ok && redisAppendCommandArgv(s.get(), 2, argv, lens) == REDIS_OK;
                }
            for (const auto& ch : have)
                if (!want.count(ch)) {
                    const char* argv[] = {"UNSUBSCRIBE", ch.c_str()};
                    const std::size_t lens[] = {11, ch.size()};
                    ok = ok && redisAppendCommandArgv(s.get(), 2, argv, lens) == REDIS_OK;
                }
            have = want;
            int done = 0;
            while (ok && !done) ok = redisBufferWrite(s.get(), &done) == REDIS_OK;
            if (ok) {
                pollfd p[2] = {{s->fd, POLLIN, 0}, {wake_pipe_[0], POLLIN, 0}};
                if (poll(p, 2, 250) > 0) {
                    if (p[1].revents) drain_pipe();
                    if (p[0].revents) ok = redisBufferRead(s.get()) == REDIS_OK;
                }
            }
            while (ok) {
                redisReply* raw = nullptr;
                if (redisGetReplyFromReader(s.get(), reinterpret_cast<void**>(&raw)) != REDIS_OK) {
                    ok = false;
                    break;
                }
                if (!raw) break;
                Reply r(raw);
                on_push(r.get());
            }
            if (!ok) {
                log(std::string("subscriber connection lost: ") + s->errstr);
                s.reset();
                down = true;
                emit(event(ClusterEvent::Kind::Down));
            }
        }
    }

    void drain_pipe() {
        char buf[64];
        while (true) {
            pollfd p{wake_pipe_[0], POLLIN, 0};
            if (poll(&p, 1, 0) <= 0) break;
            if (read(wake_pipe_[0], buf, sizeof buf) <= 0) break;
        }
    }

    const ClusterOptions opt_;
    const RedisAddress addr_;
    const std::string instance_;
    const std::function<void(const std::string&)> log_;
    std::string node_, lease_value_, prefix_;
    std::function<void()> wake_;
    int wake_pipe_[2] = {-1, -1};
    std::thread cmd_thread_, sub_thread_;

    std::mutex ev_mu_;  // events_
    std::vector<ClusterEvent> events_;
    std::size_t event_bytes_ = 0;
    std::uint64_t dropped_in_ = 0;

    std::mutex job_mu_;  // jobs_, retry_, load_, stopping_, cmd_up_
    std::condition_variable job_cv_;
    std::deque<Job> jobs_, retry_;
    std::size_t job_bytes_ = 0;
    std::uint64_t dropped_out_ = 0;
    bool stopping_ = false;
    bool cmd_up_ = true;  // until a connection fails: a first lease request tries to connect
    NodeLoad load_;
    bool have_load_ = false;

    std::mutex sub_mu_;  // want_rooms_, want_intra_
    std::set<std::string> want_rooms_, want_intra_;

    mutable std::mutex view_mu_;
    std::string view_json_ = "{}";

    // The command thread's alone.
    std::map<std::string, Leased> leased_;
    double last_cpu_ = 0;
    SteadyClock::time_point last_cpu_time_{};
    std::string last_connect_error_[2];
};

}  // namespace

std::unique_ptr<Cluster> make_redis_cluster(const ClusterOptions& options, std::string instance,
                                            std::function<void(const std::string&)> log) {
    return std::make_unique<RedisCluster>(options, std::move(instance), std::move(log));
}

}  // namespace facecast::live
