// Live tracking sessions: the Sessions manager on its own, and a replay session of the
// committed clip through the API into the timeline.
#include <sys/stat.h>
#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/server/sessions.hpp>
#include <tilf/server/tracking_run.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>

#include "api_fixture.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

const std::filesystem::path kClip = kRoot / "tests/data/studio_short.mkv";

// Sessions replay only under a media root: the committed clip's folder.
SessionsOptions with_media_root(SessionsOptions options = {}) {
  options.media_root = kClip.parent_path();
  return options;
}

nlohmann::json tracking_config() {
  std::ifstream in(kRoot / "deploy/scenes/studio/tracking.json");
  return nlohmann::json::parse(in);
}

std::string replay_uri() {
  return "replay://" + kClip.string() + "?pace=asap";
}

struct Received {
  std::mutex mutex;
  std::vector<std::pair<nlohmann::json, std::int64_t>> changes;
};

TEST(Sessions, BadSourcesAndConfigsNameTheField) {
  Sessions sessions([](const LightState&, std::int64_t, const std::string&) {});
  const auto refused = [&](const SessionRequest& r, const std::string& code,
                           const std::string& field_prefix) {
    try {
      sessions.start(r);
      ADD_FAILURE() << "accepted " << r.source;
    } catch (const SessionError& e) {
      EXPECT_EQ(e.code(), code) << e.what();
      EXPECT_EQ(e.field().rfind(field_prefix, 0), 0u) << e.field() << ": " << e.what();
    }
  };
  refused({"", tracking_config()}, "invalid", "source");
  refused({"nope://x", tracking_config()}, "invalid", "source");
  refused({"replay:///no/such/clip.mkv?pace=asap", tracking_config()}, "invalid", "source");
  refused({"v4l2:///dev/video99", tracking_config()}, "invalid", "source");
  refused({replay_uri(), nlohmann::json::array()}, "invalid", "config");
  nlohmann::json bad = tracking_config();
  bad["markers"][1]["light"] = 7;
  refused({replay_uri(), bad}, "invalid", "config.markers[1]");
  bad = tracking_config();
  bad["camera"]["fx"] = -1;
  refused({replay_uri(), bad}, "invalid", "config.camera");
  EXPECT_TRUE(sessions.list().empty());
}

TEST(Sessions, ReplayEmitsTheTrackersChangesWithTheClipsPacing) {
  Received got;
  Sessions sessions(
      [&](const LightState& state, std::int64_t t, const std::string& id) {
        EXPECT_FALSE(id.empty());
        const std::lock_guard lock(got.mutex);
        got.changes.emplace_back(to_json(state), t);
      },
      with_media_root());
  const std::string id = sessions.start({replay_uri(), tracking_config()});
  ASSERT_TRUE(sessions.wait(id, 120s));
  const SessionInfo info = *sessions.get(id);
  EXPECT_EQ(info.state, SessionState::Finished) << info.error;
  EXPECT_EQ(info.frames, 45);
  EXPECT_GT(info.fps, 0.0);
  EXPECT_GT(info.ended_ns, info.started_ns);

  // The same clip through the tracker directly (what `tilf track` prints).
  tracking::LightTracker tracker(tracking::parse_tracking_config(tracking_config()));
  const auto source = capture::open_frame_source(replay_uri());
  std::vector<tracking::TrackerEvent> expected;
  TrackingCallbacks callbacks;
  callbacks.on_event = [&](const tracking::TrackerEvent& ev) {
    if (ev.kind == tracking::TrackerEvent::Kind::Change) expected.push_back(ev);
  };
  run_tracking(*source, tracker, {}, callbacks);
  ASSERT_FALSE(expected.empty());
  ASSERT_EQ(got.changes.size(), expected.size());
  EXPECT_EQ(info.changes, static_cast<std::int64_t>(expected.size()));
  for (std::size_t i = 0; i < expected.size(); ++i) {
    EXPECT_EQ(got.changes[i].first, tracker_light_state(expected[i])) << i;
    // Wall-clock anchored, the clip's own intervals kept.
    EXPECT_EQ(got.changes[i].second - got.changes[0].second, expected[i].t_ns - expected[0].t_ns);
  }
}

TEST(Sessions, LimitStopAndRejectedChanges) {
  SessionsOptions options = with_media_root();
  options.max_running = 1;
  std::atomic<int> calls{0};
  Sessions sessions(
      [&](const LightState&, std::int64_t, const std::string&) {
        ++calls;
        throw std::runtime_error("refused by the sink");
      },
      options);
  // Realtime pacing: 1.5 s of clip, so it is still running when the second start comes.
  const std::string id =
      sessions.start({"replay://" + kClip.string() + "?pace=realtime", tracking_config()});
  try {
    sessions.start({replay_uri(), tracking_config()});
    ADD_FAILURE() << "the limit was not applied";
  } catch (const SessionError& e) {
    EXPECT_EQ(e.code(), "limit");
  }
  std::this_thread::sleep_for(700ms);
  const auto stopped = sessions.stop(id);
  ASSERT_TRUE(stopped);
  EXPECT_EQ(stopped->state, SessionState::Stopped);
  EXPECT_LT(stopped->frames, 45);
  EXPECT_EQ(stopped->rejected, calls.load());
  if (calls > 0) {
    EXPECT_EQ(stopped->last_rejection, "refused by the sink");
  }
  EXPECT_EQ(stopped->changes, 0);
  EXPECT_TRUE(sessions.stop(id));  // idempotent
  EXPECT_FALSE(sessions.stop("unknown"));
  EXPECT_EQ(sessions.running(), 0u);
  // A slot is free again.
  const std::string next = sessions.start({replay_uri(), tracking_config()});
  EXPECT_NE(next, id);
}

TEST(SessionsApi, ReplaySessionPutsTheClipsChangesOnTheTimeline) {
  ApiOptions options = with_objects();
  options.sessions = with_media_root();
  Service s("session", options);
  auto c = s.client();
  const nlohmann::json request = {{"source", replay_uri()}, {"config", tracking_config()}};
  const auto started = post_json(c, "/v1/sessions", request.dump());
  ASSERT_TRUE(started);
  ASSERT_EQ(started->status, 201) << started->body;
  const std::string id = body_of(started).at("id");
  EXPECT_EQ(started->get_header_value("Location"), "/v1/sessions/" + id);

  nlohmann::json info;
  const auto deadline = std::chrono::steady_clock::now() + 120s;
  do {
    std::this_thread::sleep_for(50ms);
    info = body_of(c.Get(("/v1/sessions/" + id).c_str()));
  } while (info.at("state") == "running" && std::chrono::steady_clock::now() < deadline);
  ASSERT_EQ(info.at("state"), "finished") << info.dump();
  EXPECT_EQ(info.at("frames"), 45);
  EXPECT_EQ(info.at("rejected"), 0) << info.dump();
  const std::int64_t changes = info.at("changes");
  ASSERT_GT(changes, 0);

  const nlohmann::json list = body_of(c.Get("/v1/sessions"));
  ASSERT_EQ(list.at("sessions").size(), 1u);
  EXPECT_EQ(list.at("sessions")[0].at("id"), id);

  const nlohmann::json timeline = body_of(c.Get("/v1/timeline"));
  ASSERT_EQ(timeline.at("events").size(), static_cast<std::size_t>(changes));
  for (const auto& e : timeline.at("events"))
    EXPECT_EQ(e.at("source"), "session/" + id);
  // The light moved: the slice at the end differs from the capture's.
  const double first_t = timeline.at("events").front().at("t");
  const double last_t = timeline.at("events").back().at("t");
  ASSERT_TRUE(s.temporal->wait_applied(changes, 60s));
  const auto start = c.Get(
      ("/v1/ilf/slice?format=exr&at=0,1,0&res=32x16&t=" + seconds_text(first_t - 1.0)).c_str());
  const auto end = c.Get(
      ("/v1/ilf/slice?format=exr&at=0,1,0&res=32x16&t=" + seconds_text(last_t + 1.0)).c_str());
  ASSERT_EQ(start->status, 200);
  ASSERT_EQ(end->status, 200);
  EXPECT_EQ(start->get_header_value("X-Tilf-Version"), "0");
  EXPECT_EQ(end->get_header_value("X-Tilf-Version"), std::to_string(changes));
  EXPECT_NE(start->body, end->body);
  // And so do the frames of the objects, where the changed lights reach them.
  const std::string frame = "/v1/frames?format=exr&camera=closeup&width=48&height=32&spp=4&t=";
  const auto frame_start = c.Get((frame + seconds_text(first_t - 1.0)).c_str());
  const auto frame_end = c.Get((frame + seconds_text(last_t + 1.0)).c_str());
  ASSERT_EQ(frame_start->status, 200) << frame_start->body;
  ASSERT_EQ(frame_end->status, 200) << frame_end->body;
  EXPECT_EQ(frame_start->get_header_value("X-Tilf-Version"), "0");
  EXPECT_EQ(frame_end->get_header_value("X-Tilf-Version"), std::to_string(changes));
  const Image a = exr_image(frame_start, s.dir), b = exr_image(frame_end, s.dir);
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  std::size_t changed = 0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const float la = luminance(a.pixels[i]), lb = luminance(b.pixels[i]);
    if (std::abs(la - lb) > 0.1f * std::max(la, lb)) ++changed;
  }
  EXPECT_GT(changed, a.pixels.size() / 10) << changed << " of " << a.pixels.size();

  const auto deleted = c.Delete(("/v1/sessions/" + id).c_str());
  ASSERT_EQ(deleted->status, 200);
  EXPECT_EQ(body_of(deleted).at("state"), "finished");
  const std::string metrics = c.Get("/v1/metrics")->body;
  EXPECT_NE(metrics.find("tilf_session_changes_total " + std::to_string(changes)),
            std::string::npos)
      << metrics;
}

TEST(SessionsApi, BadSessionRequestsAndTheLimit) {
  ApiOptions options;
  options.sessions = with_media_root();
  options.sessions.max_running = 1;
  Service s("session-limit", options);
  auto c = s.client();
  nlohmann::json bad_config = tracking_config();
  bad_config["markers"][0]["id"] = "zero";
  expect_error(post_json(c, "/v1/sessions",
                         nlohmann::json{{"source", replay_uri()}, {"config", bad_config}}.dump()),
               400, "invalid");
  expect_error(
      post_json(
          c, "/v1/sessions",
          nlohmann::json{{"source", "libcamera://nothing"}, {"config", tracking_config()}}.dump()),
      400, "invalid", "source");
  const nlohmann::json slow = {{"source", "replay://" + kClip.string() + "?pace=realtime"},
                               {"config", tracking_config()}};
  const auto first = post_json(c, "/v1/sessions", slow.dump());
  ASSERT_EQ(first->status, 201) << first->body;
  expect_error(post_json(c, "/v1/sessions", slow.dump()), 429, "limit");
  const std::string id = body_of(first).at("id");
  const auto stopped = c.Delete(("/v1/sessions/" + id).c_str());
  ASSERT_EQ(stopped->status, 200);
  EXPECT_EQ(body_of(stopped).at("state"), "stopped");
}

// A media root with the committed clip in it, and beside it a directory the network must not
// reach (a copy of the clip, which would replay fine, and a file with words in it).
struct MediaRoot {
  std::filesystem::path base = temp_dir(
      "media-" + std::string(testing::UnitTest::GetInstance()->current_test_info()->name()));
  std::filesystem::path root = base / "root", outside = base / "outside";

  MediaRoot() {
    std::filesystem::create_directories(root / "sub");
    std::filesystem::create_directories(outside);
    std::filesystem::copy_file(kClip, root / "clip.mkv");
    std::filesystem::copy_file(kRoot / "tests/data/studio_short.json", root / "clip.json");
    std::filesystem::copy_file(kClip, outside / "secret.mkv");
    std::filesystem::copy_file(kRoot / "tests/data/studio_short.json", outside / "secret.json");
    std::ofstream(outside / "words.json") << "private words";
    std::filesystem::create_directory_symlink(outside, root / "link");
  }
};

// POST /v1/sessions names a path or device: only media-root files and V4L2 devices open, and no
// refusal tells what is outside the root or whether it exists.
TEST(Sessions, NetworkSourcesAreConfinedAndRefusalsNameTheRule) {
  const MediaRoot m;
  ASSERT_EQ(::mkfifo((m.root / "fifo.json").c_str(), 0600), 0);
  SessionsOptions options;
  options.media_root = m.root;
  Sessions sessions([](const LightState&, std::int64_t, const std::string&) {}, options);
  const auto refused = [&](const std::string& source, const std::string& rule) {
    const auto t0 = std::chrono::steady_clock::now();
    try {
      sessions.start({source, tracking_config()});
      ADD_FAILURE() << "accepted " << source;
    } catch (const SessionError& e) {
      const std::string msg = e.what();
      EXPECT_EQ(e.code(), "invalid") << msg;
      EXPECT_EQ(e.field(), "source") << msg;
      // The URI as sent, then the rule: nothing read from a file, nothing about its existence.
      const std::string prefix = "source: " + source + ": ";
      ASSERT_EQ(msg.rfind(prefix, 0), 0u) << msg;
      const std::string reason = msg.substr(prefix.size());
      EXPECT_NE(reason.find(rule), std::string::npos) << source << " -> " << msg;
      for (const char* leak : {"root:", "private", "No such file", "exist", "JSON", "last read"})
        EXPECT_EQ(reason.find(leak), std::string::npos) << source << " -> " << msg;
    }
    EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s) << source;  // nothing hangs
  };
  const std::string outside = "replay path is outside the media root";
  refused("replay:///etc/shadow", outside);
  refused("replay:///etc/passwd?pace=asap", outside);
  refused("replay:///etc/no-such-file", outside);
  refused("replay://../../x", outside);
  refused("replay://../outside/secret.mkv", outside);
  refused("replay://" + (m.outside / "secret.mkv").string(), outside);
  refused("replay://link/secret.mkv", outside);  // a symlink out of the root
  refused("replay://link/words.json", outside);
  refused("replay://clip.mkv?timestamps=/etc/passwd", "timestamps path is outside the media root");
  refused("replay://clip.mkv?timestamps=link/words.json",
          "timestamps path is outside the media root");
  refused("replay://sub", "not a regular file");
  refused("replay://" + m.root.string(), "not a regular file");
  refused("replay://clip.mkv?timestamps=fifo.json", "not a regular file");
  refused("replay://clip.mkv%00.txt", "NUL");
  refused("replay://clip.mkv?timestamps=clip.json%00x", "NUL");
  refused("replay://clip%0d%0a.mkv", "control characters");
  refused("v4l2:///dev/null", "v4l2 device must be a V4L2 character device");
  refused("v4l2:///dev/vda", "v4l2 device must be a V4L2 character device");
  refused("v4l2://" + (m.root / "clip.mkv").string(),
          "v4l2 device must be a V4L2 character device");
  refused("libcamera:///etc/passwd", "camera");
  EXPECT_EQ(sessions.running(), 0u);
  // Inside the root, relative to it: accepted.
  const std::string id = sessions.start({"replay://sub/../clip.mkv?pace=asap", tracking_config()});
  ASSERT_TRUE(sessions.wait(id, 120s));
  EXPECT_EQ(sessions.get(id)->state, SessionState::Finished) << sessions.get(id)->error;

  // Without a media root, replay is refused outright, with what to do about it.
  Sessions closed([](const LightState&, std::int64_t, const std::string&) {});
  try {
    closed.start({"replay://" + (m.root / "clip.mkv").string(), tracking_config()});
    ADD_FAILURE() << "replayed without a media root";
  } catch (const SessionError& e) {
    EXPECT_NE(std::string(e.what()).find("--media-root"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Sessions([](const LightState&, std::int64_t, const std::string&) {},
                        [&] {
                          SessionsOptions o;
                          o.media_root = m.base / "missing";
                          return o;
                        }()),
               std::invalid_argument);
}

// The clip's frames a minute apart: DELETE must not wait for the next one.
TEST(SessionsApi, DeleteStopsASlowReplayAtOnce) {
  const MediaRoot m;
  capture::FrameTimestamps slow;
  for (int i = 0; i < 45; ++i)
    slow.t_ns.push_back(std::int64_t{60'000'000'000} * i);
  capture::write_frame_timestamps(m.root / "slow.json", slow);
  ApiOptions options;
  options.sessions.media_root = m.root;
  Service s("session-stop", options);
  auto c = s.client();
  const nlohmann::json request = {{"source", "replay://clip.mkv?timestamps=slow.json"},
                                  {"config", tracking_config()}};
  const auto started = post_json(c, "/v1/sessions", request.dump());
  ASSERT_EQ(started->status, 201) << started->body;
  const std::string id = body_of(started).at("id");
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (s.api->sessions().get(id)->frames < 1 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(10ms);
  ASSERT_EQ(s.api->sessions().get(id)->frames, 1);  // now waiting a minute for frame 2
  std::this_thread::sleep_for(100ms);
  const auto t0 = std::chrono::steady_clock::now();
  const auto stopped = c.Delete(("/v1/sessions/" + id).c_str());
  const auto took = std::chrono::steady_clock::now() - t0;
  ASSERT_TRUE(stopped);
  ASSERT_EQ(stopped->status, 200) << stopped->body;
  EXPECT_EQ(body_of(stopped).at("state"), "stopped");
  EXPECT_LT(took, 1s) << std::chrono::duration<double>(took).count() << " s";
}

}  // namespace
}  // namespace tilf::server::test
