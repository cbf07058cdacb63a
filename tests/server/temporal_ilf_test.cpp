// The temporal ILF: validation before anything is stored, the DCP worker's coalescing, snapshots
// at any time t, and identical snapshots after a restart replays the timeline.
#include <gtest/gtest.h>
#include <unistd.h>
#include <tilf/server/sqlite_timeline.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <atomic>
#include <functional>
#include <thread>

#include "../ilf/probe_fixture.hpp"
#include "sqlite_lock.hpp"

namespace tilf::server {
namespace {

using namespace std::chrono_literals;

struct Capture {
  Scene room;
  std::shared_ptr<const ilf::Ilf> ilf;
  Capture() {
    const test::RoomProbes probes("simple-room", {32, 16, 8, 1});
    room = probes.scene;
    ilf = std::make_shared<const ilf::Ilf>(
        ilf::build_ilf(probes.grid({2, 1, 2}), room, room.lights, ilf::BuildOptions{}));
  }
};

const Capture& capture() {
  static const Capture c;
  return c;
}

// A snapshot's predicted samples (the atlas's texels): what the tests compare.
std::vector<Rgb> samples(const ilf::Ilf& i) {
  std::vector<Rgb> out(i.sample_count());
  for (std::size_t e = 0; e < out.size(); ++e)
    out[e] = i.sample(e);
  return out;
}

TemporalIlfOptions small() {
  TemporalIlfOptions o;
  o.dcp.upoints = 512;
  return o;
}

class TemporalIlfTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = std::filesystem::temp_directory_path() /
          ("tilf-temporal-" + std::to_string(::getpid()) + "-" +
           ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".sqlite");
    remove();
  }
  void TearDown() override { remove(); }
  void remove() {
    for (const char* suffix : {"", "-wal", "-shm"})
      std::filesystem::remove(db_.string() + suffix);
  }
  std::unique_ptr<TemporalIlf> open(Timeline& t, const TemporalIlfOptions& o = small()) {
    return std::make_unique<TemporalIlf>(capture().room, capture().ilf,
                                         current_light_state(capture().room), t, o);
  }
  // What a DCP of its own predicts after applying the changes one by one from the capture:
  // the reference for every snapshot. One DCP per test, set back to the captured state before
  // each use (its precompute is most of the test's time).
  std::vector<Rgb> reference(const std::vector<nlohmann::json>& changes) {
    if (!reference_dcp_) {
      reference_dcp_ = std::make_unique<ilf::Dcp>(capture().ilf, capture().room,
                                                  current_light_state(capture().room), small().dcp);
    }
    ilf::Dcp& dcp = *reference_dcp_;
    dcp.apply(current_light_state(capture().room));
    for (const nlohmann::json& c : changes)
      dcp.apply(parse_light_state(c, dcp.lights_scene()));
    std::vector<Rgb> out = samples(dcp.snapshot().materialize());
    EXPECT_GT(out.size(), 1000u);
    return out;
  }
  std::filesystem::path db_;
  std::unique_ptr<ilf::Dcp> reference_dcp_;
};

nlohmann::json spot(std::initializer_list<std::pair<const std::string, nlohmann::json>> fields) {
  nlohmann::json l = {{"id", "spot"}};
  for (const auto& [k, v] : fields)
    l[k] = v;
  return {{"lights", {l}}};
}

// A change as the HTTP layer hands it over: JSON converted once, then posted typed.
Accepted post(TemporalIlf& t, const nlohmann::json& body, const std::string& source) {
  return t.post(parse_change(body), source);
}

nlohmann::json lights(const TemporalIlf& t) {
  return to_json(t.lights());
}

void expect_code(TemporalIlf& t, const nlohmann::json& body, const std::string& code,
                 const std::string& field) {
  try {
    post(t, body, "test");
    ADD_FAILURE() << "accepted " << body.dump();
  } catch (const ChangeError& e) {
    EXPECT_EQ(ilf::change_error_code_name(e.code()), code) << e.what();
    EXPECT_EQ(e.field(), field) << e.what();
  }
}

TEST_F(TemporalIlfTest, RejectsBadChangesBeforeStoringAnything) {
  SqliteTimeline timeline(db_);
  auto t = open(timeline);
  const Accepted ok = post(*t, spot({{"intensity", 0.5}}), "test");
  EXPECT_EQ(ok.event_id, 1);
  EXPECT_EQ(ok.version, 1);
  const nlohmann::json before = lights(*t);

  expect_code(*t, {{"lights", {{{"id", "nope"}}}}}, "unknown_light", "lights[0].id");
  expect_code(*t, spot({{"position", {0.0, 50.0, 0.0}}}), "invalid", "lights[0].position");
  expect_code(*t, spot({{"intensity", "bright"}}), "invalid", "lights[0].intensity");
  expect_code(*t, spot({{"intensity", -1.0}}), "invalid", "lights[0].intensity");
  expect_code(*t, {{"lights", "spot"}}, "invalid", "lights");
  expect_code(*t, nlohmann::json::array(), "invalid", "");
  nlohmann::json late = spot({{"intensity", 0.2}});
  late["t"] = 1.0;  // long before the first event
  expect_code(*t, late, "conflict", "t");
  late["t"] = "soon";
  expect_code(*t, late, "invalid", "t");
  late["t"] = 1e300;
  expect_code(*t, late, "invalid", "t");

  EXPECT_EQ(timeline.size(), 1u);  // only the good one
  EXPECT_EQ(lights(*t), before);
}

TEST_F(TemporalIlfTest, WorkerCoalescesABurstAndPredictsWhatADcpWould) {
  SqliteTimeline timeline(db_);
  auto t = open(timeline);
  std::vector<nlohmann::json> changes;
  for (int i = 0; i < 30; ++i) {
    changes.push_back(
        spot({{"position", {-2.0 + 0.1 * i, 5.5, 0.5}}, {"intensity", 0.5 + 0.01 * i}}));
    post(*t, changes.back(), "burst");
  }
  ASSERT_TRUE(t->wait_applied(30, 20s));
  const TemporalStats st = t->stats();
  EXPECT_EQ(st.events, 30);
  EXPECT_EQ(st.applied_version, 30);
  // Every event is applied exactly once, in its own run or folded into a later one (how many
  // fold depends on the speeds of disk and DCP; the replay test folds deterministically).
  EXPECT_EQ(st.dcp_runs + st.coalesced, 30u);
  EXPECT_GT(st.rays, 0u);
  EXPECT_EQ(samples(t->latest().snapshot.materialize()), reference({changes.back()}));
}

TEST_F(TemporalIlfTest, SnapshotAtTimeIsTheLatestEventAtOrBeforeIt) {
  SqliteTimeline timeline(db_);
  auto t = open(timeline);
  nlohmann::json move = spot({{"position", {2.0, 5.5, 0.0}}});
  nlohmann::json dim = spot({{"intensity", 0.3}});
  move["t"] = 100.0;
  dim["t"] = 200.0;
  post(*t, move, "a");
  post(*t, dim, "b");
  ASSERT_TRUE(t->wait_applied(2, 20s));
  const std::int64_t s = 1'000'000'000;
  EXPECT_EQ(t->at(50 * s).version, 0);
  EXPECT_EQ(samples(t->at(50 * s).snapshot.materialize()), reference({}));
  const SnapshotAt mid = t->at(150 * s);  // coalesced away by the worker, or not: recomputed
  EXPECT_EQ(mid.version, 1);
  EXPECT_EQ(mid.t_ns, 100 * s);
  move.erase("t"), dim.erase("t");
  EXPECT_EQ(samples(mid.snapshot.materialize()), reference({move}));
  EXPECT_EQ(t->at(250 * s).version, 2);
  EXPECT_EQ(samples(t->at(250 * s).snapshot.materialize()), reference({move, dim}));
  // The worker's own state is untouched by the recomputation.
  EXPECT_EQ(samples(t->latest().snapshot.materialize()), reference({move, dim}));
}

TEST_F(TemporalIlfTest, StateAtAnyVersionIsTheSameFromCheckpointsAfterARestart) {
  // Checkpoints every 4 events: versions before, at and between them, live and replayed.
  TemporalIlfOptions o = small();
  o.checkpoint_every = 4;
  SqliteTimeline timeline(db_);
  std::vector<nlohmann::json> changes;
  {
    auto t = open(timeline, o);
    for (int k = 0; k < 11; ++k) {
      nlohmann::json c = k % 3 == 0 ? spot({{"position", {0.5 * k - 2.0, 5.0, 0.3 * k - 1.0}}})
                                    : spot({{"intensity", 0.1 + 0.07 * k}});
      c["t"] = 10.0 * (k + 1);
      post(*t, c, "test");
      c.erase("t");
      changes.push_back(c);
    }
    ASSERT_TRUE(t->wait_applied(11, 20s));
  }
  auto t = open(timeline, o);  // replayed
  const std::int64_t s = 1'000'000'000;
  for (const int version : {3, 4, 5, 8, 9, 11}) {
    const SnapshotAt at = t->at(10 * version * s + s);
    ASSERT_EQ(at.version, version);
    EXPECT_EQ(samples(at.snapshot.materialize()),
              reference({changes.begin(), changes.begin() + version}))
        << version;
  }
}

TEST_F(TemporalIlfTest, RestartReplaysTheTimelineAndRecomputesIdentically) {
  std::vector<Rgb> before;
  {
    SqliteTimeline timeline(db_);
    auto t = open(timeline);
    post(*t, spot({{"position", {-1.0, 5.0, 1.0}}, {"color", {1.0, 0.5, 0.2}}}), "a");
    post(*t, spot({{"on", false}}), "b");
    post(*t, spot({{"on", true}, {"intensity", 0.7}}), "c");
    ASSERT_TRUE(t->wait_applied(3, 20s));
    before = samples(t->latest().snapshot.materialize());
  }
  SqliteTimeline timeline(db_);
  auto t = open(timeline);
  ASSERT_TRUE(t->wait_applied(3, 20s));
  EXPECT_EQ(t->stats().events, 3);
  EXPECT_EQ(t->stats().dcp_runs, 1u);  // the stored events are folded into one run
  EXPECT_EQ(t->stats().coalesced, 2u);
  EXPECT_EQ(samples(t->latest().snapshot.materialize()), before);
  EXPECT_FLOAT_EQ(lights(*t)["lights"][0]["intensity"].get<float>(), 0.7f);
}

nlohmann::json bulb_at(double x, double t) {
  return {{"id", "bulb"},    {"type", "point"}, {"position", {x, 3.0, -3.0}},
          {"intensity", 20}, {"radius", 0.05},  {"t", t}};
}

Accepted remove_light(TemporalIlf& t, const std::string& id, double t_s) {
  return t.post(light_removal(id, static_cast<std::int64_t>(t_s * 1e9)), "test");
}

// Lights added and removed: each version's snapshot is what a DCP of its own gives after the
// events up to it, also predicted while the worker holds other lights, and after a restart
// (checkpoints between them) the same bit for bit; refused ones change nothing.
TEST_F(TemporalIlfTest, LightsAddedAndRemovedAreExactAtEveryVersionAndAfterARestart) {
  TemporalIlfOptions o = small();
  o.checkpoint_every = 2;
  o.snapshot_cache = 0;  // past versions are predicted from the worker's DCP
  std::vector<std::vector<Rgb>> at_version;
  const std::int64_t s = 1'000'000'000;
  {
    SqliteTimeline timeline(db_);
    auto t = open(timeline, o);
    EXPECT_EQ(t->post(parse_light_addition(bulb_at(3.0, 10.0)), "test").event_id, 1);
    post(*t, {{"lights", {{{"id", "bulb"}, {"intensity", 0.5}}}}, {"t", 20.0}}, "test");
    EXPECT_EQ(remove_light(*t, "spot", 30.0).event_id, 3);
    ASSERT_TRUE(t->wait_applied(3, 20s));
    // Refused: nothing stored, nothing changed.
    const nlohmann::json before = lights(*t);
    const auto refused = [&](const std::function<void()>& post_it, const std::string& code,
                             const std::string& field) {
      try {
        post_it();
        ADD_FAILURE() << "accepted";
      } catch (const ChangeError& e) {
        EXPECT_EQ(ilf::change_error_code_name(e.code()), code) << e.what();
        EXPECT_EQ(e.field(), field) << e.what();
      }
    };
    refused([&] { t->post(parse_light_addition(bulb_at(-3.0, 40.0)), "test"); }, "conflict",
            "lights[0].id");
    refused([&] { remove_light(*t, "spot", 40.0); }, "unknown_light", "lights[0].id");
    refused([&] { post(*t, spot({{"on", true}}), "test"); }, "unknown_light", "lights[0].id");
    nlohmann::json outside = bulb_at(0.0, 40.0);
    outside["id"] = "far";
    outside["position"] = {0.0, 50.0, 0.0};
    refused([&] { t->post(parse_light_addition(outside), "test"); }, "invalid",
            "lights[0].position");
    outside["position"] = {0.0, 1e38, 0.0};
    refused([&] { t->post(parse_light_addition(outside), "test"); }, "invalid",
            "lights[0].position");
    outside["position"] = {0.0, 3.0, 0.0};
    outside["radius"] = 3e38;
    refused([&] { t->post(parse_light_addition(outside), "test"); }, "invalid", "lights[0].radius");
    outside["intensity"] = 3e38;
    outside["radius"] = 0.05;
    outside["color"] = 1000;
    refused([&] { t->post(parse_light_addition(outside), "test"); }, "invalid",
            "lights[0].intensity");
    refused([&] { parse_light_addition({{"id", "x"}, {"type", "point"}}); }, "invalid", "position");
    refused(
        [&] {
          parse_light_addition(
              {{"id", "a/b"}, {"type", "point"}, {"position", {0, 3, 0}}, {"intensity", 1}});
        },
        "invalid", "id");
    refused(
        [&] {
          parse_change({{"lights", {{{"id", "spot"}, {"remove", true}}}}});
        },
        "invalid", "lights[0].remove");
    EXPECT_EQ(timeline.size(), 3u);
    EXPECT_EQ(lights(*t), before);
    ASSERT_EQ(before["lights"].size(), 1u);
    EXPECT_EQ(before["lights"][0]["id"], "bulb");
    EXPECT_FALSE(t->light("spot"));
    EXPECT_EQ(t->light("bulb")->emission, Rgb(20.0f));
    for (int v = 0; v <= 3; ++v)
      at_version.push_back(samples(t->at(10 * v * s + s).snapshot.materialize()));
  }
  // The reference: a DCP of its own, the events applied one by one.
  ilf::Dcp dcp(capture().ilf, capture().room, current_light_state(capture().room), small().dcp);
  EXPECT_EQ(at_version[0], samples(dcp.snapshot().materialize()));
  dcp.apply(parse_light_addition(bulb_at(3.0, 10.0)).lights);
  EXPECT_EQ(at_version[1], samples(dcp.snapshot().materialize()));
  dcp.apply(
      parse_light_state({{"lights", {{{"id", "bulb"}, {"intensity", 0.5}}}}}, dcp.lights_scene()));
  EXPECT_EQ(at_version[2], samples(dcp.snapshot().materialize()));
  dcp.remove_light("spot");
  EXPECT_EQ(at_version[3], samples(dcp.snapshot().materialize()));
  EXPECT_NE(at_version[1], at_version[0]);
  EXPECT_NE(at_version[2], at_version[1]);
  EXPECT_NE(at_version[3], at_version[2]);

  SqliteTimeline timeline(db_);
  auto t = open(timeline, o);  // replayed
  ASSERT_TRUE(t->wait_applied(3, 20s));
  EXPECT_EQ(samples(t->latest().snapshot.materialize()), at_version[3]);
  for (int v = 0; v <= 3; ++v)
    EXPECT_EQ(samples(t->at(10 * v * s + s).snapshot.materialize()), at_version[v]) << v;
  EXPECT_FALSE(t->light("spot"));
  EXPECT_EQ(t->light("bulb")->intensity, 0.5f);
  // A removed id may be added again: a new light, the versions before keep the old one.
  nlohmann::json lamp = bulb_at(-3.0, 40.0);
  lamp["id"] = "spot";
  EXPECT_EQ(t->post(parse_light_addition(lamp), "test").event_id, 4);
  ASSERT_TRUE(t->wait_applied(4, 20s));
  EXPECT_NE(samples(t->at(41 * s).snapshot.materialize()), at_version[3]);
  EXPECT_EQ(t->light("spot")->type, LightType::Point);
  for (int v = 0; v <= 3; ++v)
    EXPECT_EQ(samples(t->at(10 * v * s + s).snapshot.materialize()), at_version[v]) << v;
}

double now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

// One far-future t would push every later change after it (t never decreases): t is bounded by
// what int64 ns hold and by the allowed skew past the clock.
TEST_F(TemporalIlfTest, TimesAreBoundedByInt64NsAndBySkewPastTheClock) {
  SqliteTimeline timeline(db_);
  auto t = open(timeline);
  nlohmann::json change = spot({{"intensity", 0.2}});
  for (const double bad : {9e9, 9.3e9, 1e11, now_s() + 60.0, -1.0}) {
    change["t"] = bad;
    expect_code(*t, change, "invalid", "t");
  }
  EXPECT_EQ(timeline.size(), 0u);
  change["t"] = now_s() + 1.0;  // within the default 5 s
  EXPECT_EQ(post(*t, change, "test").event_id, 1);
  const Accepted later = post(*t, spot({{"intensity", 0.3}}), "test");  // no t: now, or t's end
  EXPECT_LT(static_cast<double>(later.t_ns) * 1e-9, now_s() + 5.0);

  SqliteTimeline lenient_timeline(db_.string() + "-lenient");
  TemporalIlfOptions lenient = small();
  lenient.max_future_skew = 120.0;
  auto l = open(lenient_timeline, lenient);
  change["t"] = now_s() + 60.0;
  EXPECT_EQ(post(*l, change, "test").event_id, 1);
  l.reset();
  for (const char* suffix : {"-lenient", "-lenient-wal", "-lenient-shm"})
    std::filesystem::remove(db_.string() + suffix);
}

// A change to the values the lights have already: no event, no version; the answer names the
// current one.
// Each light added keeps a DCP response for the process's life: the lights present at once and
// the additions since start are bounded; a refused addition stores nothing.
TEST_F(TemporalIlfTest, LightsAddedAreBoundedAtOnceAndSinceStart) {
  TemporalIlfOptions o = small();
  const std::size_t captured = capture().ilf->lights.size();
  o.max_lights = captured + 1;
  o.max_added_lights = 2;
  SqliteTimeline timeline(db_);
  auto t = open(timeline, o);
  const auto limited = [&](const std::function<void()>& post_it) {
    try {
      post_it();
      ADD_FAILURE() << "accepted";
    } catch (const ChangeError& e) {
      EXPECT_EQ(ilf::change_error_code_name(e.code()), std::string("limit")) << e.what();
    }
  };
  const auto bulb = [](const std::string& id, double t_s) {
    nlohmann::json b = bulb_at(3.0, t_s);
    b["id"] = id;
    return parse_light_addition(b);
  };
  ASSERT_EQ(lights(*t)["lights"].size(), captured);
  t->post(bulb("a", 10.0), "test");
  limited([&] { t->post(bulb("b", 11.0), "test"); });  // two more than captured at once
  remove_light(*t, "a", 12.0);
  t->post(bulb("b", 13.0), "test");  // one more again: the second addition
  remove_light(*t, "b", 14.0);
  limited([&] { t->post(bulb("c", 15.0), "test"); });  // room for it, but a third addition
  EXPECT_EQ(timeline.size(), 4u);
  EXPECT_EQ(lights(*t)["lights"].size(), captured);
  // Changes to present lights and removals stay open.
  remove_light(*t, "spot", 16.0);
  EXPECT_EQ(timeline.size(), 5u);
}

TEST_F(TemporalIlfTest, AChangeThatChangesNothingTakesNoVersion) {
  SqliteTimeline timeline(db_);
  auto t = open(timeline);
  const nlohmann::json captured = lights(*t)["lights"][0];
  const Accepted same = post(*t, spot({{"intensity", captured["intensity"]}}), "test");
  EXPECT_TRUE(same.unchanged);
  EXPECT_EQ(same.event_id, 0);
  EXPECT_EQ(same.version, 0);
  EXPECT_EQ(timeline.size(), 0u);

  const Accepted dim = post(*t, spot({{"intensity", 0.5}}), "test");
  EXPECT_FALSE(dim.unchanged);
  EXPECT_EQ(dim.event_id, 1);
  nlohmann::json again = spot({{"intensity", 0.5}, {"on", captured["on"]}});
  again["t"] = now_s();  // a time does not make it a change
  const Accepted repeat = post(*t, again, "test");
  EXPECT_TRUE(repeat.unchanged);
  EXPECT_EQ(repeat.event_id, 1);
  EXPECT_EQ(repeat.version, 1);
  EXPECT_EQ(repeat.t_ns, dim.t_ns);
  EXPECT_EQ(timeline.size(), 1u);
  EXPECT_EQ(t->stats().events, 1);
  again["t"] = 1.0;  // before the timeline's end: a conflict still, changed or not
  expect_code(*t, again, "conflict", "t");
  // One field that differs makes the whole body an event.
  EXPECT_EQ(post(*t, spot({{"intensity", 0.5}, {"on", false}}), "test").event_id, 2);
  EXPECT_EQ(timeline.size(), 2u);
}

// The database locked by another process past the busy timeout: the posts of the failed commit
// (concurrent ones share it) are refused with a TimelineError and change nothing visible; the
// next post, once the lock is gone, is stored, validated against what is durable (the failed
// change is not in the state it is compared with), in order after the events before.
TEST_F(TemporalIlfTest, AFailedCommitChangesNothingAndTheNextChangeIsStored) {
  TimelineOptions options;
  options.busy_timeout = 200ms;
  SqliteTimeline timeline(db_, options);
  auto t = open(timeline);
  EXPECT_EQ(post(*t, spot({{"intensity", 0.5}}), "test").event_id, 1);
  const nlohmann::json before = lights(*t);
  {
    test::SqliteLock lock(db_);
    std::atomic<int> refused{0};
    std::vector<std::thread> posters;
    for (int i = 0; i < 4; ++i) {
      posters.emplace_back([&, i] {
        try {
          post(*t, spot({{"intensity", 0.1 * (i + 1)}}), "test");
        } catch (const TimelineError&) {
          ++refused;
        }
      });
    }
    for (std::thread& p : posters)
      p.join();
    EXPECT_EQ(refused, 4);
    EXPECT_EQ(lights(*t), before);  // memory did not run ahead of the disk
    EXPECT_EQ(t->stats().events, 1);
    EXPECT_TRUE(timeline.failing());
  }
  // The same value as a refused change: a real change against the durable state.
  const Accepted a = post(*t, spot({{"intensity", 0.1}}), "test");
  EXPECT_FALSE(a.unchanged);
  EXPECT_EQ(a.event_id, 2);
  EXPECT_FLOAT_EQ(lights(*t)["lights"][0]["intensity"].get<float>(), 0.1f);
  EXPECT_EQ(post(*t, spot({{"intensity", 0.2}}), "test").event_id, 3);
  EXPECT_FALSE(timeline.failing());
  ASSERT_TRUE(t->wait_applied(3, 20s));
  EXPECT_EQ(timeline.size(), 3u);
  EXPECT_EQ(samples(t->latest().snapshot.materialize()), reference({spot({{"intensity", 0.2}})}));
}

}  // namespace
}  // namespace tilf::server
