// The shared timeline against a real PostgreSQL 15: one throwaway cluster for this binary
// (pg_cluster.hpp), a database per test. The store's order across writers, two `tilf serve`
// replicas on one database (the same ids and order on both timelines and SSE streams, the same
// frames), kill -9 of a replica and a crash of the database during bursts of posts (no
// acknowledged change lost, recovery without a restart), a replica started after 10^4 events,
// bad or unreachable URLs, and tracking sessions shared by two replicas (one runner, stops
// from either, the other taking over after kill -9).
#include <libpq-fe.h>
#include <tilf/server/pg_timeline.hpp>
#include <tilf/server/sessions.hpp>

#include <atomic>
#include <map>
#include <mutex>
#include <set>

#include "../../server/src/pg_connection.hpp"
#include "api_fixture.hpp"
#include "pg_cluster.hpp"
#include "serve_process.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

class Postgres : public ::testing::Test {
 protected:
  static void SetUpTestSuite() { cluster_ = std::make_unique<PgCluster>(); }
  static void TearDownTestSuite() { cluster_.reset(); }
  static const PgCluster& cluster() { return *cluster_; }
  // A database named after the running test.
  static std::string database() {
    std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    for (char& c : name)
      c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return cluster().database(name.substr(0, 60));
  }
  static const std::filesystem::path& ilf_file() {
    static const std::filesystem::path path = saved_ilf(temp_dir("pg-ilf"));
    return path;
  }

 private:
  static inline std::unique_ptr<PgCluster> cluster_;
};

nlohmann::json dim(const std::string& light, double intensity) {
  return {{"lights", {{{"id", light}, {"intensity", intensity}}}}};
}

// A replica: `tilf serve` on the shared database, with the studio's objects for frames.
struct Replica {
  ServeProcess process;
  int port = 0;
  Replica(const std::string& url, const std::string& tag, const std::filesystem::path& ilf,
          const std::vector<std::string>& extra = {})
      : process(ilf.parent_path(), ilf, url, tag, with_objects(extra)),
        port(process.wait_for_port(120s)) {}
  static std::vector<std::string> with_objects(std::vector<std::string> args) {
    args.insert(args.begin(), {"--objects", kObjects.string()});
    return args;
  }
  httplib::Client client() const { return client_on(port); }
};

// Posters on the given ports (one thread each) until stop(): every 202 is kept as acked.
class Burst {
 public:
  explicit Burst(const std::vector<int>& ports) {
    const char* lights[] = {"spot", "panel1", "panel2"};
    for (std::size_t k = 0; k < ports.size(); ++k) {
      threads_.emplace_back([this, port = ports[k], light = lights[k % 3], k] {
        auto c = client_on(port);
        c.set_read_timeout(10, 0);
        for (int i = 0; !stop_; ++i) {
          const nlohmann::json body = dim(light, 0.001 * (1 + i) + 0.2 * static_cast<double>(k));
          const auto r = post_json(c, "/v1/changes", body.dump());
          if (!r) break;           // the replica is gone: this one was not acknowledged
          if (r->status == 503) {  // the database is away: try again shortly
            std::this_thread::sleep_for(20ms);
            continue;
          }
          if (r->status != 202) break;
          const std::lock_guard lock(mutex_);
          acked_[body_of(r).at("event_id").get<std::int64_t>()] = body;
        }
      });
    }
  }
  ~Burst() { stop(); }
  void stop() {
    stop_ = true;
    for (auto& t : threads_)
      if (t.joinable()) t.join();
  }
  std::size_t acked() const {
    const std::lock_guard lock(mutex_);
    return acked_.size();
  }
  bool wait_acked(std::size_t n, std::chrono::seconds timeout) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (acked() < n && std::chrono::steady_clock::now() < end)
      std::this_thread::sleep_for(2ms);
    return acked() >= n;
  }
  std::map<std::int64_t, nlohmann::json> events() const {
    const std::lock_guard lock(mutex_);
    return acked_;
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::int64_t, nlohmann::json> acked_;
  std::atomic<bool> stop_{false};
  std::vector<std::thread> threads_;
};

// Every event the replica lists: ids 1, 2, … with times that never decrease, and each
// acknowledged change at its id as it was sent.
nlohmann::json expect_whole_timeline(httplib::Client& c,
                                     const std::map<std::int64_t, nlohmann::json>& acked) {
  const nlohmann::json all = body_of(c.Get("/v1/timeline?after=0&limit=10000"));
  const auto& events = all.at("events");
  for (std::size_t i = 0; i < events.size(); ++i) {
    EXPECT_EQ(events[i].at("id"), static_cast<std::int64_t>(i + 1));
    if (i > 0) {
      EXPECT_GE(events[i].at("t_ns"), events[i - 1].at("t_ns"));
    }
  }
  for (const auto& [id, body] : acked) {
    EXPECT_LE(id, static_cast<std::int64_t>(events.size())) << "acknowledged event lost";
    if (id <= static_cast<std::int64_t>(events.size())) {
      EXPECT_EQ(events[id - 1].at("state"), body) << id;
    }
  }
  return events;
}

// Waits until the replica's timeline ends at event id (it follows the others).
bool wait_events(httplib::Client& c, std::int64_t id, std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    const nlohmann::json health = body_of(c.Get("/v1/health/ready"));
    if (health.is_object() && health.value("events", std::int64_t{-1}) >= id &&
        health.value("applied_version", std::int64_t{-1}) >= id)
      return true;
    std::this_thread::sleep_for(20ms);
  }
  return false;
}

// Waits until path answers status (the replicas notice the database's state on their own).
int wait_status(httplib::Client& c, const std::string& path, int status,
                std::chrono::seconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  int got = -1;
  while ((got = c.Get(path)->status) != status && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(20ms);
  return got;
}

// The largest difference between two EXR frames, relative to the brighter pixel.
float frame_difference(const httplib::Result& a, const httplib::Result& b,
                       const std::filesystem::path& dir) {
  const Image x = exr_image(a, dir), y = exr_image(b, dir);
  EXPECT_EQ(x.pixels.size(), y.pixels.size());
  float worst = x.pixels.size() == y.pixels.size() ? 0.0f : 1.0f;
  for (std::size_t i = 0; i < x.pixels.size() && i < y.pixels.size(); ++i) {
    const Rgb d = glm::abs(x.pixels[i] - y.pixels[i]);
    worst = std::max(worst, max_component(d) / std::max(1e-6f, max_component(x.pixels[i])));
  }
  return worst;
}

std::string frame_path(double t) {
  return "/v1/frames?format=exr&width=48&height=27&spp=2&t=" + seconds_text(t);
}

TEST_F(Postgres, TwoWritersShareOneGaplessOrderAndAnnounceTheirEvents) {
  const std::string url = database();
  PgTimeline a(url), b(url);
  EXPECT_TRUE(a.shared());
  EXPECT_EQ(a.name().find("password"), std::string::npos);
  // Four writers, two on each store, in group commits.
  std::vector<std::thread> writers;
  for (int w = 0; w < 4; ++w) {
    writers.emplace_back([&, w] {
      PgTimeline& store = w % 2 == 0 ? a : b;
      for (int i = 0; i < 25; ++i)
        store.append(1000 + i, "writer/" + std::to_string(w), dim("spot", 0.01 * i));
    });
  }
  for (auto& t : writers)
    t.join();
  const std::vector<TimelineEvent> seen_a = a.after(0, 1000), seen_b = b.after(0, 1000);
  ASSERT_EQ(seen_a.size(), 100u);
  ASSERT_EQ(seen_b.size(), 100u);
  std::map<std::string, int> per_writer;
  for (std::size_t i = 0; i < seen_a.size(); ++i) {
    EXPECT_EQ(seen_a[i].id, static_cast<std::int64_t>(i + 1));
    EXPECT_EQ(seen_a[i].id, seen_b[i].id);
    EXPECT_EQ(seen_a[i].state, seen_b[i].state);
    EXPECT_EQ(seen_a[i].source, seen_b[i].source);
    if (i > 0) {
      EXPECT_GE(seen_a[i].t_ns, seen_a[i - 1].t_ns);
    }
    ++per_writer[seen_a[i].source];
  }
  EXPECT_EQ(per_writer.size(), 4u);
  for (const auto& [source, n] : per_writer)
    EXPECT_EQ(n, 25) << source;
  EXPECT_EQ(b.size(), 100u);
  EXPECT_EQ(b.last_id(), 100);
  EXPECT_EQ(b.last().t_ns, seen_a.back().t_ns);
  EXPECT_EQ(b.latest_at(1000).id, b.range(1000, 1000, 1000).back().id);

  // A time another writer has passed is moved up to the newest, never behind it.
  const std::int64_t before = b.last_id();
  const TimelineEvent late = a.append(5, "late", dim("spot", 0.5));
  EXPECT_EQ(late.id, 101);
  EXPECT_EQ(late.t_ns, seen_a.back().t_ns);
  // The other store hears of it (NOTIFY) without polling; the writer's own store, which
  // returned the event, is not woken for it.
  EXPECT_TRUE(b.wait_appended(before, 5s));
  EXPECT_EQ(b.after(before, 10).size(), 1u);
  EXPECT_FALSE(a.wait_appended(before, 200ms));

  // Checkpoints: every replica computes the same one; the first stored stays.
  a.put_checkpoint({50, seen_a[49].t_ns}, dim("spot", 0.25));
  b.put_checkpoint({50, seen_a[49].t_ns}, dim("spot", 0.75));
  const auto checkpoint = b.checkpoint(60);
  ASSERT_TRUE(checkpoint);
  EXPECT_EQ(checkpoint->first.id, 50);
  EXPECT_EQ(checkpoint->second, dim("spot", 0.25));
  EXPECT_FALSE(b.checkpoint(49));
}

// Writers on connections of their own contend for the counter row at once. Each writer's times
// start where the one before it ends, so an event committed after another writer's later one
// shows a decreasing t unless moved up; a follower reading by id all along must never find a
// gap (an id passed whose event commits later), and every append returns what was stored.
TEST_F(Postgres, ConcurrentWritersTakeGaplessIdsInCommitOrderAndTimesThatNeverDecrease) {
  const std::string url = database();
  constexpr int kWriters = 4, kEach = 40;
  std::vector<std::unique_ptr<PgTimeline>> stores;
  for (int w = 0; w < kWriters; ++w)
    stores.push_back(std::make_unique<PgTimeline>(url));
  const PgTimeline reader(url);
  std::atomic<bool> writing{true};
  std::vector<TimelineEvent> followed;
  std::thread follower([&] {
    for (bool last = false; !last;) {
      last = !writing;
      for (TimelineEvent& e : reader.after(followed.empty() ? 0 : followed.back().id, 1000))
        followed.push_back(std::move(e));
    }
  });
  std::vector<std::vector<TimelineEvent>> returned(kWriters);
  std::vector<std::thread> writers;
  for (int w = 0; w < kWriters; ++w) {
    writers.emplace_back([&, w] {
      for (int i = 0; i < kEach; ++i) {
        try {
          returned[w].push_back(stores[w]->append(std::int64_t{1000} * w + i,
                                                  "writer/" + std::to_string(w), dim("spot", i)));
        } catch (const TimelineError& e) {
          ADD_FAILURE() << e.what();
        }
      }
    });
  }
  for (auto& t : writers)
    t.join();
  writing = false;
  follower.join();
  ASSERT_EQ(followed.size(), std::size_t{kWriters * kEach});
  for (std::size_t i = 0; i < followed.size(); ++i) {
    ASSERT_EQ(followed[i].id, static_cast<std::int64_t>(i + 1)) << "a gap the follower passed";
    if (i > 0) {
      EXPECT_GE(followed[i].t_ns, followed[i - 1].t_ns) << "at id " << followed[i].id;
    }
  }
  for (int w = 0; w < kWriters; ++w) {
    ASSERT_EQ(returned[w].size(), std::size_t{kEach});
    for (const TimelineEvent& e : returned[w]) {
      const TimelineEvent& stored = followed[static_cast<std::size_t>(e.id - 1)];
      EXPECT_EQ(stored.source, e.source);
      EXPECT_EQ(stored.t_ns, e.t_ns) << "at id " << e.id;
      EXPECT_EQ(stored.state, e.state);
    }
  }
  // The writers did interleave: some events were moved up past their own writer's next time.
  const auto moved = std::count_if(followed.begin(), followed.end(), [](const TimelineEvent& e) {
    return e.t_ns >= 1000 * (std::stoll(e.source.substr(7)) + 1);
  });
  EXPECT_GT(moved, 0);
}

// Every commit waits for the WAL flush, even on a server (or a connection) whose default is
// synchronous_commit off: right after an append returns, the WAL is flushed up to its end.
TEST_F(Postgres, ACommitIsFlushedBeforeItReturnsWhateverTheServersDefault) {
  const std::string url = database();
  PgTimeline store(url + "&options=-c%20synchronous_commit%3Doff");
  PgConnection probe(url, "probe");
  EXPECT_EQ(probe.exec("SHOW synchronous_commit").text(0, 0), "on");
  for (int i = 0; i < 10; ++i) {
    store.append(i, "flushed", dim("spot", 0.1 * i));
    EXPECT_EQ(
        probe.exec("SELECT pg_current_wal_flush_lsn() >= pg_current_wal_insert_lsn()").text(0, 0),
        "t")
        << "append " << i << " returned before its commit was flushed";
  }
}

TEST_F(Postgres, BadUrlsAndAnUnreachableDatabaseAreClearErrorsAtStart) {
  const auto expect_refused = [](const std::string& url, const std::string& says) {
    try {
      PgTimeline t(url);
      ADD_FAILURE() << url << " was accepted";
    } catch (const TimelineError& e) {
      EXPECT_NE(std::string(e.what()).find(says), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find("s3cret"), std::string::npos) << e.what();
    }
  };
  expect_refused("postgresql://tilf:s3cret@/tilf?host=/nonexistent&port=1", "cannot connect");
  expect_refused(cluster().unreachable(), "cannot connect");
  expect_refused("postgresql://[::1/tilf", "not a PostgreSQL URL");
  expect_refused("postgresql://h/db?nonsense=1", "not a PostgreSQL URL");
  // The service says which option is wrong and exits before loading anything.
  const auto dir = ilf_file().parent_path();
  for (const std::string& url : {std::string("postgresql://[::1/tilf"), cluster().unreachable()}) {
    ServeProcess p(dir, ilf_file(), url, "bad-url");
    EXPECT_EQ(p.wait_for_port(30s), 0);
    EXPECT_NE(p.log().find("--db: "), std::string::npos) << p.log();
  }
}

TEST_F(Postgres, TwoReplicasShowTheSameTimelineStreamsAndFrames) {
  const std::string url = database();
  Replica a(url, "two-a", ilf_file()), b(url, "two-b", ilf_file());
  ASSERT_GT(a.port, 0) << a.process.log();
  ASSERT_GT(b.port, 0) << b.process.log();
  constexpr std::size_t kEach = 12;
  const auto changes = [](const std::vector<SseEvent>& e) {
    return change_ids(e).size() >= 2 * kEach;
  };
  SseReader stream_a(a.port, {}, "/v1/timeline/stream?after=0", changes);
  SseReader stream_b(b.port, {}, "/v1/timeline/stream?after=0", changes);
  // Posts to both at once: one order for all of them.
  std::vector<std::thread> posters;
  for (const Replica* r : {&a, &b}) {
    posters.emplace_back([r, light = r == &a ? "spot" : "panel1"] {
      auto c = r->client();
      for (std::size_t i = 0; i < kEach; ++i)
        ASSERT_EQ(post_json(c, "/v1/changes", dim(light, 0.05 * (i + 1)).dump())->status, 202);
    });
  }
  for (auto& t : posters)
    t.join();
  auto ca = a.client(), cb = b.client();
  ASSERT_TRUE(wait_events(ca, 2 * kEach, 30s));
  ASSERT_TRUE(wait_events(cb, 2 * kEach, 30s));
  const nlohmann::json events_a = expect_whole_timeline(ca, {});
  const nlohmann::json events_b = expect_whole_timeline(cb, {});
  ASSERT_EQ(events_a.size(), 2 * kEach);
  EXPECT_EQ(events_a, events_b);  // ids, times, sources and states
  EXPECT_EQ(body_of(ca.Get("/v1/lights")), body_of(cb.Get("/v1/lights")));

  ASSERT_TRUE(stream_a.wait(30s));
  ASSERT_TRUE(stream_b.wait(30s));
  std::vector<std::pair<std::string, nlohmann::json>> sse_a, sse_b;
  for (const auto& [stream, out] : {std::pair{&stream_a, &sse_a}, std::pair{&stream_b, &sse_b}})
    for (const SseEvent& e : stream->events())
      if (e.event == "change") out->emplace_back(e.id, nlohmann::json::parse(e.data).at("state"));
  ASSERT_EQ(sse_a.size(), 2 * kEach);
  EXPECT_EQ(sse_a, sse_b);
  for (std::size_t i = 0; i < sse_a.size(); ++i) {
    EXPECT_EQ(sse_a[i].first, std::to_string(i + 1));
    EXPECT_EQ(sse_a[i].second, events_a[i].at("state"));
  }

  // Frames at the same times from both: before the changes, midway, at the end.
  const auto dir = temp_dir("pg-frames");
  bool bit_exact = true;
  for (const std::size_t i : {std::size_t{0}, kEach, 2 * kEach - 1}) {
    const double t = events_a[i].at("t").get<double>() - (i == 0 ? 1e-3 : 0.0);
    const auto fa = ca.Get(frame_path(t)), fb = cb.Get(frame_path(t));
    ASSERT_TRUE(fa && fb);
    ASSERT_EQ(fa->status, 200) << fa->body;
    ASSERT_EQ(fb->status, 200) << fb->body;
    EXPECT_EQ(fa->get_header_value("X-Tilf-Version"), fb->get_header_value("X-Tilf-Version"));
    EXPECT_LE(frame_difference(fa, fb, dir), 1e-5f) << "at event " << i;
    bit_exact = bit_exact && fa->body == fb->body;
  }
  RecordProperty("frames_bit_exact", bit_exact ? "yes" : "no");
}

TEST_F(Postgres, KillingAReplicaDuringABurstLosesNoAcknowledgedChange) {
  const std::string url = database();
  auto a = std::make_unique<Replica>(url, "kill-a", ilf_file());
  Replica b(url, "kill-b", ilf_file());
  ASSERT_GT(a->port, 0) << a->process.log();
  ASSERT_GT(b.port, 0) << b.process.log();
  Burst burst({a->port, a->port, b.port});
  ASSERT_TRUE(burst.wait_acked(60, 60s));
  a->process.signal(SIGKILL);  // mid-burst: its posters are still sending
  ASSERT_TRUE(burst.wait_acked(burst.acked() + 10, 30s));  // the other replica carries on
  burst.stop();
  a.reset();
  auto cb = b.client();
  const auto acked = burst.events();
  ASSERT_TRUE(wait_events(cb, acked.rbegin()->first, 30s));
  expect_whole_timeline(cb, acked);
  // A replica started again on the database sees the same.
  Replica again(url, "kill-again", ilf_file());
  ASSERT_GT(again.port, 0) << again.process.log();
  auto cc = again.client();
  EXPECT_EQ(expect_whole_timeline(cc, acked), expect_whole_timeline(cb, acked));
}

TEST_F(Postgres, ACrashOfTheDatabaseLosesNothingAndTheReplicasRecover) {
  const std::string url = database();
  Replica a(url, "crash-a", ilf_file()), b(url, "crash-b", ilf_file());
  ASSERT_GT(a.port, 0) << a.process.log();
  ASSERT_GT(b.port, 0) << b.process.log();
  auto ca = a.client(), cb = b.client();
  {
    Burst burst({a.port, b.port});
    ASSERT_TRUE(burst.wait_acked(40, 60s));
    cluster().crash();  // pg_ctl stop -m immediate, mid-burst
    const std::size_t at_crash = burst.acked();
    // While it is away: changes and readiness answer 503, liveness 200.
    expect_error(post_json(ca, "/v1/changes", dim("spot", 0.9).dump()), 503, "unavailable");
    EXPECT_EQ(ca.Get("/v1/health/live")->status, 200);
    EXPECT_EQ(wait_status(ca, "/v1/health/ready", 503, 10s), 503);
    EXPECT_EQ(wait_status(cb, "/v1/health", 503, 10s), 503);
    EXPECT_LE(burst.acked(), at_crash + 2);  // at most the commits the crash beat to their answer
    cluster().start();
    // Back without a restart of the replicas: the posters' retries are accepted again.
    ASSERT_TRUE(burst.wait_acked(burst.acked() + 20, 60s)) << a.process.log();
    burst.stop();
    const auto acked = burst.events();
    ASSERT_TRUE(wait_events(ca, acked.rbegin()->first, 30s));
    ASSERT_TRUE(wait_events(cb, acked.rbegin()->first, 30s));
    EXPECT_EQ(expect_whole_timeline(ca, acked), expect_whole_timeline(cb, acked));
  }
  EXPECT_EQ(wait_status(ca, "/v1/health/ready", 200, 10s), 200);
  EXPECT_EQ(wait_status(cb, "/v1/health", 200, 10s), 200);
}

TEST_F(Postgres, AReplicaStartedAfterTenThousandEventsIsReadyWithTheSameFrames) {
  const std::string url = database();
  Replica a(url, "late-a", ilf_file());
  ASSERT_GT(a.port, 0) << a.process.log();
  {
    // 10^4 changes in a few group commits, straight into the store (HTTP would take a minute).
    PgTimeline store(url);
    std::vector<std::uint64_t> tickets;
    const std::int64_t t0 = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                std::chrono::system_clock::now().time_since_epoch())
                                .count() -
                            std::int64_t{10'000'000'000};
    for (int i = 0; i < 10'000; ++i)
      tickets.push_back(store.stage(t0 + std::int64_t{i} * 1'000'000, "bulk",
                                    dim(i % 2 == 0 ? "spot" : "panel2", 0.1 + 1e-4 * i)));
    for (const std::uint64_t ticket : tickets)
      store.commit(ticket);
    EXPECT_LE(store.commit_stats().commits, 10);
  }
  auto ca = a.client();
  ASSERT_TRUE(wait_events(ca, 10'000, 60s));  // the running replica followed them
  Replica late(url, "late-b", ilf_file());
  ASSERT_GT(late.port, 0) << late.process.log();
  auto cl = late.client();
  const auto ready = cl.Get("/v1/health/ready");
  ASSERT_TRUE(wait_events(cl, 10'000, 60s));
  EXPECT_EQ(cl.Get("/v1/health/ready")->status, 200) << ready->body;
  EXPECT_EQ(body_of(cl.Get("/v1/lights")), body_of(ca.Get("/v1/lights")));
  const nlohmann::json page = body_of(ca.Get("/v1/timeline?after=4999&limit=1"));
  const auto dir = temp_dir("pg-late");
  for (const double t : {page.at("events")[0].at("t").get<double>(), 0.0}) {
    const std::string path =
        t > 0.0 ? frame_path(t) : "/v1/frames?format=exr&width=48&height=27&spp=2";
    const auto fa = ca.Get(path), fl = cl.Get(path);
    ASSERT_EQ(fa->status, 200) << fa->body;
    ASSERT_EQ(fl->status, 200) << fl->body;
    EXPECT_EQ(fa->get_header_value("X-Tilf-Version"), fl->get_header_value("X-Tilf-Version"));
    EXPECT_LE(frame_difference(fa, fl, dir), 1e-5f) << t;
  }
}

// media/clip.mkv: the studio clip looped with its 45 frames 100 ms apart, so that a session
// on it keeps running, and shows the clip's light changes every 4.5 s, until stopped.
std::filesystem::path looped_media(const std::filesystem::path& dir) {
  const auto media = dir / "media";
  std::filesystem::create_directories(media);
  std::filesystem::copy_file(kRoot / "tests/data/studio_short.mkv", media / "clip.mkv",
                             std::filesystem::copy_options::overwrite_existing);
  std::string t_ns = "0";
  for (int i = 1; i < 45; ++i)
    t_ns.append(", ").append(std::to_string(std::int64_t{100'000'000} * i));
  std::ofstream(media / "clip.json")
      << R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": [)" << t_ns << "]}";
  return media;
}

nlohmann::json get_session(httplib::Client& c, const std::string& id) {
  return body_of(c.Get(("/v1/sessions/" + id).c_str()));
}

// Polls the session on c until done(it) holds or the timeout passes; the last answer.
template <typename Done>
nlohmann::json wait_session(httplib::Client& c, const std::string& id, std::chrono::seconds timeout,
                            Done done) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  nlohmann::json s = get_session(c, id);
  while (!(s.is_object() && done(s)) && std::chrono::steady_clock::now() < end) {
    std::this_thread::sleep_for(50ms);
    s = get_session(c, id);
  }
  return s;
}

std::int64_t session_changes_posted(httplib::Client& c) {
  const auto r = c.Get("/v1/metrics");
  if (!r) return -1;
  static const std::string kName = "\ntilf_session_changes_total ";
  const auto at = r->body.find(kName);
  return at == std::string::npos ? -1 : std::stoll(r->body.substr(at + kName.size()));
}

// Replicas started together, so that their starts overlap: (tag, extra arguments) each.
std::vector<std::unique_ptr<Replica>> start_replicas(
    const std::string& url,
    const std::vector<std::pair<std::string, std::vector<std::string>>>& specs,
    const std::filesystem::path& ilf) {
  std::vector<std::unique_ptr<Replica>> out(specs.size());
  std::vector<std::thread> starts;
  for (std::size_t i = 0; i < specs.size(); ++i)
    starts.emplace_back(
        [&, i] { out[i] = std::make_unique<Replica>(url, specs[i].first, ilf, specs[i].second); });
  for (auto& t : starts)
    t.join();
  return out;
}

std::string post_session(httplib::Client& c, const std::string& source, std::string* owner) {
  std::ifstream config(kRoot / "deploy/scenes/studio/tracking.json");
  const nlohmann::json request = {{"source", source}, {"config", nlohmann::json::parse(config)}};
  const auto r = post_json(c, "/v1/sessions", request.dump());
  if (!r || r->status != 201) return "";
  *owner = body_of(r).value("owner", "");
  return body_of(r).at("id");
}

TEST_F(Postgres, ASessionRunsOnOneReplicaAndMovesToAnotherWhenItDies) {
  const std::string url = database();
  const auto media = looped_media(temp_dir("pg-sessions"));
  const std::vector<std::string> args = {"--media-root", media.string()};
  auto replicas = start_replicas(url, {{"sessions-a", args}, {"sessions-b", args}}, ilf_file());
  std::unique_ptr<Replica>& a = replicas[0];
  Replica& b = *replicas[1];
  ASSERT_GT(a->port, 0) << a->process.log();
  ASSERT_GT(b.port, 0) << b.process.log();
  auto ca = a->client(), cb = b.client();
  std::ifstream config(kRoot / "deploy/scenes/studio/tracking.json");
  const nlohmann::json request = {{"source", "replay://clip.mkv?loop=1"},
                                  {"config", nlohmann::json::parse(config)}};
  const auto first = post_json(ca, "/v1/sessions", request.dump());
  const auto second = post_json(ca, "/v1/sessions", request.dump());
  ASSERT_EQ(first->status, 201) << first->body;
  ASSERT_EQ(second->status, 201) << second->body;
  const std::string id = body_of(first).at("id"), other = body_of(second).at("id");
  const std::string owner_a = body_of(first).value("owner", "");
  ASSERT_FALSE(owner_a.empty()) << first->body;

  // B lists A's sessions under their ids, with A's figures.
  const nlohmann::json on_b =
      wait_session(cb, id, 10s, [](const nlohmann::json& s) { return s.at("frames") >= 2; });
  ASSERT_GE(on_b.value("frames", 0), 2) << on_b << b.process.log();
  EXPECT_EQ(on_b.at("owner"), owner_a);
  EXPECT_EQ(on_b.at("state"), "running");
  const nlohmann::json listed = body_of(cb.Get("/v1/sessions"));
  ASSERT_EQ(listed.at("sessions").size(), 2u) << listed;
  EXPECT_EQ(listed.at("sessions")[0].at("id"), id);
  EXPECT_EQ(listed.at("sessions")[1].at("id"), other);

  // Stopped on B, the other is stopped on both: A ran it and stops it.
  const auto stopped_on_b = cb.Delete(("/v1/sessions/" + other).c_str());
  ASSERT_TRUE(stopped_on_b);
  EXPECT_EQ(stopped_on_b->status, 200) << stopped_on_b->body;
  EXPECT_EQ(body_of(stopped_on_b).at("state"), "stopped") << stopped_on_b->body;
  EXPECT_EQ(get_session(ca, other).at("state"), "stopped");

  // Only A runs the first one: B, whose poll saw it several times by now, left it alone.
  std::this_thread::sleep_for(1200ms);
  EXPECT_EQ(get_session(cb, id).at("owner"), owner_a);
  EXPECT_EQ(get_session(ca, id).at("state"), "running");
  EXPECT_EQ(session_changes_posted(cb), 0);

  // kill -9 of A: B takes the session over and goes on from about where A was.
  const std::int64_t frames_on_a = get_session(ca, id).at("frames");
  a->process.signal(SIGKILL);
  a.reset();
  const auto killed = std::chrono::steady_clock::now();
  const nlohmann::json moved = wait_session(cb, id, 10s, [&](const nlohmann::json& s) {
    return s.at("owner") != owner_a && s.at("frames") > frames_on_a;
  });
  const double took =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - killed).count();
  ASSERT_NE(moved.at("owner"), owner_a) << moved << b.process.log();
  EXPECT_FALSE(moved.at("owner").get<std::string>().empty());
  EXPECT_EQ(moved.at("state"), "running") << moved;
  EXPECT_GT(moved.at("frames"), frames_on_a);
  RecordProperty("takeover_seconds", std::to_string(took));

  // Its changes, B's now, reach the timeline as the session's (a loop pass shows two).
  const auto end = std::chrono::steady_clock::now() + 15s;
  while (session_changes_posted(cb) < 1 && std::chrono::steady_clock::now() < end)
    std::this_thread::sleep_for(50ms);
  ASSERT_GE(session_changes_posted(cb), 1) << b.process.log();
  const nlohmann::json events = body_of(cb.Get("/v1/timeline?after=0&limit=10000")).at("events");
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events.back().at("source"), "session/" + id);

  // DELETE on B stops it there.
  const auto stopped = cb.Delete(("/v1/sessions/" + id).c_str());
  ASSERT_TRUE(stopped);
  EXPECT_EQ(stopped->status, 200) << stopped->body;
  EXPECT_EQ(body_of(stopped).at("state"), "stopped");
  EXPECT_EQ(body_of(stopped).at("owner"), moved.at("owner"));
  const std::int64_t frames = body_of(stopped).at("frames");
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(get_session(cb, id).at("frames"), frames);  // no frame after the stop
}

// SIGTERM hands a replica's sessions over; a replica at --max-sessions takes none over until
// it has room; one whose --media-root lacks the clip ends the session as failed.
TEST_F(Postgres, SessionsAreHandedOverOnSigtermWithinTheLimitAndFailWhereTheSourceIsMissing) {
  const std::string url = database();
  const auto dir = temp_dir("pg-sessions-handover");
  const auto media = looped_media(dir);
  // C's media root holds the clip under another name only.
  const auto other = looped_media(dir / "c");
  std::filesystem::rename(other / "clip.mkv", other / "other.mkv");
  std::filesystem::rename(other / "clip.json", other / "other.json");
  auto replicas =
      start_replicas(url,
                     {{"handover-a", {"--media-root", media.string()}},
                      {"handover-b", {"--media-root", media.string(), "--max-sessions", "1"}},
                      {"handover-c", {"--media-root", other.string(), "--max-sessions", "1"}}},
                     ilf_file());
  for (const auto& r : replicas)
    ASSERT_GT(r->port, 0) << r->process.log();
  auto ca = replicas[0]->client(), cb = replicas[1]->client(), cc = replicas[2]->client();
  std::string owner_a, owner_b, owner_c;
  const std::string id_b = post_session(cb, "replay://clip.mkv?loop=1", &owner_b);
  const std::string id_c = post_session(cc, "replay://other.mkv?loop=1", &owner_c);
  const std::string id = post_session(ca, "replay://clip.mkv?loop=1", &owner_a);
  ASSERT_FALSE(id_b.empty() || id_c.empty() || id.empty());
  wait_session(ca, id, 10s, [](const nlohmann::json& s) { return s.at("frames") >= 2; });

  // SIGTERM of A: its session is left running for another replica, but B and C are full.
  replicas[0]->process.signal(SIGTERM);
  const int status = replicas[0]->process.wait_exit(30s);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << status << replicas[0]->process.log();
  replicas[0].reset();
  const nlohmann::json left = get_session(cb, id);
  EXPECT_EQ(left.at("state"), "running") << left;
  EXPECT_GE(left.at("frames"), 2);
  std::this_thread::sleep_for(1200ms);
  EXPECT_EQ(get_session(cb, id).at("owner"), owner_a) << "B and C are at their limit";

  // B stops its own session and has room: it takes A's over.
  const auto stopped = cb.Delete(("/v1/sessions/" + id_b).c_str());
  ASSERT_TRUE(stopped);
  EXPECT_EQ(body_of(stopped).at("state"), "stopped");
  const nlohmann::json moved = wait_session(cb, id, 10s, [&](const nlohmann::json& s) {
    return s.at("owner") == owner_b && s.at("frames") > left.at("frames");
  });
  EXPECT_EQ(moved.at("owner"), owner_b) << moved << replicas[1]->process.log();
  EXPECT_EQ(moved.at("state"), "running");
  EXPECT_GT(moved.at("frames"), left.at("frames"));

  // C gets room, then B dies: C takes the session over and cannot open its clip.
  const auto stopped_c = cc.Delete(("/v1/sessions/" + id_c).c_str());
  ASSERT_TRUE(stopped_c);
  EXPECT_EQ(body_of(stopped_c).at("state"), "stopped");
  replicas[1]->process.signal(SIGKILL);
  replicas[1].reset();
  const nlohmann::json failed =
      wait_session(cc, id, 10s, [](const nlohmann::json& s) { return s.at("state") != "running"; });
  EXPECT_EQ(failed.at("state"), "failed") << failed << replicas[2]->process.log();
  EXPECT_NE(failed.value("error", "").find("source: replay://clip.mkv"), std::string::npos)
      << failed;
  EXPECT_EQ(failed.at("owner"), owner_c);
  EXPECT_EQ(get_session(cc, id_b).at("state"), "stopped");
}

// Ends the connections that hold sessions' advisory locks (pg_sessions.cpp's lock class), as
// a network cut or a database failover would; how many.
int cut_session_holds(const std::string& url) {
  const std::unique_ptr<PGconn, decltype(&PQfinish)> conn(PQconnectdb(url.c_str()), &PQfinish);
  if (PQstatus(conn.get()) != CONNECTION_OK) return -1;
  const std::unique_ptr<PGresult, decltype(&PQclear)> r(
      PQexec(conn.get(),
             "SELECT count(pg_terminate_backend(pid)) FROM pg_locks"
             " WHERE locktype = 'advisory' AND classid = 1953066087 AND granted"),
      &PQclear);
  return PQresultStatus(r.get()) == PGRES_TUPLES_OK ? std::atoi(PQgetvalue(r.get(), 0, 0)) : -1;
}

// True as soon as done() holds once: asking again could meet a state that has moved on.
template <typename Done>
bool wait_until(std::chrono::seconds timeout, Done done) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  for (;;) {
    if (done()) return true;
    if (std::chrono::steady_clock::now() >= end) return false;
    std::this_thread::sleep_for(20ms);
  }
}

// Two Sessions on one database in this process, as two replicas: when the runner's hold is
// cut (its lock's connection ended, the process alive), the runner stops the session at its
// next poll and writes nothing more, and the other goes on with it.
TEST_F(Postgres, ARunnerWhoseHoldIsCutStopsAndTheOtherGoesOn) {
  SessionsOptions options;
  options.media_root = looped_media(temp_dir("pg-sessions-cut"));
  options.shared_db = database();
  options.poll = 200ms;
  // The changes' times, as each posts them.
  std::mutex mutex;
  std::vector<std::int64_t> posted_a, posted_b;
  const auto posts = [&](std::vector<std::int64_t>& to) {
    return [&](const LightState&, std::int64_t t_ns, const std::string&) {
      const std::lock_guard lock(mutex);
      to.push_back(t_ns);
    };
  };
  const auto count = [&](const std::vector<std::int64_t>& posted) {
    const std::lock_guard lock(mutex);
    return posted.size();
  };
  Sessions a(posts(posted_a), options);
  Sessions b(posts(posted_b), options);
  std::ifstream config(kRoot / "deploy/scenes/studio/tracking.json");
  const std::string id = a.start({"replay://clip.mkv?loop=1", nlohmann::json::parse(config)});
  const std::string owner_a = a.get(id)->owner;
  ASSERT_TRUE(wait_until(10s, [&] { return b.get(id)->frames >= 2 && count(posted_a) >= 1; }));
  EXPECT_EQ(b.get(id)->owner, owner_a);
  EXPECT_EQ(b.running(), 0u);
  EXPECT_EQ(b.local().size(), 0u);

  ASSERT_EQ(cut_session_holds(*options.shared_db), 1);
  ASSERT_TRUE(wait_until(10s, [&] { return a.running() == 0 && b.running() == 1; }))
      << a.running() << " " << b.running();
  const std::int64_t frames = b.get(id)->frames;
  const std::string owner_b = b.get(id)->owner;
  EXPECT_NE(owner_b, owner_a);
  EXPECT_EQ(a.get(id)->owner, owner_b);  // A lists the row now, not its ended run
  EXPECT_EQ(a.get(id)->state, SessionState::Running);
  EXPECT_TRUE(wait_until(10s, [&] { return b.get(id)->frames > frames; }));
  const std::size_t by_a = count(posted_a);
  ASSERT_TRUE(wait_until(10s, [&] { return count(posted_b) >= 1; }));  // a loop pass: 4.5 s
  EXPECT_EQ(count(posted_a), by_a);                                    // A tracks no more
  {
    // B keeps A's time base: its changes lie a whole number of the clip's 100 ms frames
    // after A's (a new base would put them anywhere).
    const std::lock_guard lock(mutex);
    for (const std::int64_t t : posted_b) {
      EXPECT_GT(t, posted_a.front());
      EXPECT_EQ((t - posted_a.front()) % 100'000'000, 0) << t - posted_a.front();
    }
  }

  const auto stopped = a.stop(id);  // from A, run by B
  ASSERT_TRUE(stopped);
  EXPECT_EQ(stopped->state, SessionState::Stopped);
  EXPECT_EQ(b.get(id)->state, SessionState::Stopped);
  EXPECT_EQ(b.running(), 0u);
}

// A stop is acknowledged only once it is recorded: while the database is away it is refused
// (TimelineError, the API's 503) and the session is not ended, since after the database came
// back another replica would resume a session whose end it never saw.
TEST_F(Postgres, AStopIsRefusedWhileTheDatabaseIsAwayAndHoldsOnceItIsBack) {
  SessionsOptions options;
  options.media_root = looped_media(temp_dir("pg-sessions-away"));
  options.shared_db = database();
  options.poll = 200ms;
  const auto ignore = [](const LightState&, std::int64_t, const std::string&) {};
  Sessions a(ignore, options);
  std::ifstream config(kRoot / "deploy/scenes/studio/tracking.json");
  const std::string id = a.start({"replay://clip.mkv?loop=1", nlohmann::json::parse(config)});
  ASSERT_TRUE(wait_until(10s, [&] { return a.get(id)->frames >= 2; }));

  cluster().crash();
  EXPECT_THROW(a.stop(id), TimelineError);
  cluster().start();
  // Back: the database answers A, which runs the session (the run from before, until its
  // steward finds the hold gone with the old connection, then the one it takes over), and a
  // stop now holds for every replica whichever run it meets. A's own figures need no
  // database, so they alone cannot say it is back.
  ASSERT_TRUE(wait_until(20s, [&] {
    try {
      return !a.list().empty() && a.running() == 1 && a.get(id)->state == SessionState::Running;
    } catch (const TimelineError&) {
      return false;  // reconnecting
    }
  }));
  const auto stopped = a.stop(id);
  ASSERT_TRUE(stopped);
  EXPECT_EQ(stopped->state, SessionState::Stopped);
  Sessions b(ignore, options);
  EXPECT_TRUE(wait_until(5s, [&] { return b.get(id)->state == SessionState::Stopped; }));
  std::this_thread::sleep_for(4 * options.poll);  // B's steward had rounds to adopt it in
  EXPECT_EQ(b.running(), 0u);
  EXPECT_EQ(a.running(), 0u);
}

}  // namespace
}  // namespace tilf::server::test
