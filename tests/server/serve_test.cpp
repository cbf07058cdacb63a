// `tilf serve` as a process: the address on stdout, a clean stop on SIGTERM, and durability:
// kill -9 during a burst of accepted POSTs, restart, every acknowledged event is there in order
// and the snapshots recompute identically.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/render/image_io.hpp>

#include <chrono>
#include <fstream>
#include <sstream>

#include "api_fixture.hpp"

extern char** environ;

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

// A `tilf serve` child with its output in a log file.
class ServeProcess {
 public:
  ServeProcess(const std::filesystem::path& dir, const std::filesystem::path& ilf,
               const std::filesystem::path& db, const std::string& tag,
               const std::vector<std::string>& extra = {})
      : log_(dir / ("serve-" + tag + ".log")) {
    std::vector<std::string> args = {TILF_EXE,  "serve",          "--ilf",     ilf.string(),
                                     "--scene", kStudio.string(), "--db",      db.string(),
                                     "--bind",  "127.0.0.1:0",    "--upoints", "256"};
    args.insert(args.end(), extra.begin(), extra.end());
    std::vector<char*> argv;
    for (std::string& a : args)
      argv.push_back(a.data());
    argv.push_back(nullptr);
    posix_spawn_file_actions_t actions;
    posix_spawn_file_actions_init(&actions);
    posix_spawn_file_actions_addopen(&actions, 1, log_.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
    posix_spawn_file_actions_adddup2(&actions, 1, 2);
    const int rc = posix_spawn(&pid_, TILF_EXE, &actions, nullptr, argv.data(), environ);
    posix_spawn_file_actions_destroy(&actions);
    if (rc != 0) throw std::runtime_error("cannot start " + std::string(TILF_EXE));
  }
  ~ServeProcess() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
  }

  std::string log() const {
    std::ifstream in(log_);
    return {std::istreambuf_iterator<char>(in), {}};
  }

  // The port from the "tilf serving http://127.0.0.1:PORT/v1" line (0 if it died first).
  int wait_for_port(std::chrono::seconds timeout) {
    static const std::string kLine = "tilf serving http://127.0.0.1:";
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      const std::string text = log();
      if (const auto at = text.find(kLine); at != std::string::npos) {
        const auto digits = at + kLine.size();
        const auto stop = text.find("/v1", digits);
        if (stop != std::string::npos) return std::stoi(text.substr(digits, stop - digits));
      }
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return 0;
      }
      std::this_thread::sleep_for(20ms);
    }
    return 0;
  }

  void signal(int sig) const { kill(pid_, sig); }
  // The exit status after a signal, or -1 on timeout.
  int wait_exit(std::chrono::seconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      int status = 0;
      if (waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = -1;
        return status;
      }
      std::this_thread::sleep_for(20ms);
    }
    return -1;
  }

 private:
  std::filesystem::path log_;
  pid_t pid_ = -1;
};

std::filesystem::path saved_ilf(const std::filesystem::path& dir) {
  const std::filesystem::path path = dir / "studio.tilf";
  ilf::save_ilf(path, *studio().ilf);
  return path;
}

httplib::Client client_on(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_tcp_nodelay(true);
  c.set_read_timeout(30, 0);
  c.set_connection_timeout(2, 0);
  return c;
}

TEST(Serve, PrintsItsAddressAndStopsCleanlyOnSigterm) {
  const auto dir = temp_dir("serve");
  const auto ilf = saved_ilf(dir);
  std::ofstream(dir / "token") << "tok-0123456789abcdef\n";
  {
    ServeProcess p(dir, ilf, dir / "t.sqlite", "first", {"--token-file", (dir / "token").string()});
    const int port = p.wait_for_port(120s);
    ASSERT_GT(port, 0) << p.log();
    auto c = client_on(port);
    EXPECT_EQ(c.Get("/v1/health")->status, 200);
    expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.5)), 401, "unauthorized");
    const auto ok = post_json(c, "/v1/changes", intensity_change("spot", 0.5),
                              {{"Authorization", "Bearer tok-0123456789abcdef"}});
    ASSERT_EQ(ok->status, 202) << ok->body;
    // An open stream must not hold the stop up.
    SseReader reader(port, {}, "/v1/timeline/stream", nullptr);
    std::this_thread::sleep_for(200ms);
    p.signal(SIGTERM);
    const int status = p.wait_exit(30s);
    ASSERT_NE(status, -1) << "no exit after SIGTERM\n" << p.log();
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status << "\n" << p.log();
    EXPECT_NE(p.log().find("SIGTERM: stopping"), std::string::npos) << p.log();
  }
  // Restarted on the same database: the event was replayed.
  ServeProcess again(dir, ilf, dir / "t.sqlite", "second");
  const int port = again.wait_for_port(120s);
  ASSERT_GT(port, 0) << again.log();
  auto c = client_on(port);
  const nlohmann::json timeline = body_of(c.Get("/v1/timeline"));
  ASSERT_EQ(timeline.at("events").size(), 1u);
  EXPECT_FLOAT_EQ(body_of(c.Get("/v1/lights/spot")).at("light").at("intensity").get<float>(), 0.5f);
  again.signal(SIGINT);
  EXPECT_NE(again.wait_exit(30s), -1);
}

TEST(Serve, BadArgumentsFailWithAMessage) {
  const auto dir = temp_dir("serve-bad");
  const auto ilf = saved_ilf(dir);
  ServeProcess p(dir, ilf, dir / "t.sqlite", "bad-bind", {"--bind", "127.0.0.1:99999"});
  EXPECT_EQ(p.wait_for_port(60s), 0);
  EXPECT_NE(p.log().find("--bind"), std::string::npos) << p.log();
}

TEST(Serve, KillDuringABurstLosesNoAcknowledgedEvent) {
  const auto dir = temp_dir("serve-kill");
  const auto ilf = saved_ilf(dir);
  const auto db = dir / "timeline.sqlite";
  std::map<std::int64_t, nlohmann::json> acked;  // event id → body as sent
  std::string slice_before;
  double slice_t = 0.0;
  {
    ServeProcess p(dir, ilf, db, "burst");
    const int port = p.wait_for_port(120s);
    ASSERT_GT(port, 0) << p.log();
    std::mutex mutex;
    std::atomic<bool> dead{false};
    std::vector<std::thread> posters;
    const char* lights[] = {"spot", "panel1", "panel2"};
    for (int k = 0; k < 3; ++k) {
      posters.emplace_back([&, k] {
        auto c = client_on(port);
        for (int i = 0; !dead; ++i) {
          const nlohmann::json body =
              nlohmann::json::parse(intensity_change(lights[k], 0.001 * (1 + i) + 0.2 * k));
          const auto r = post_json(c, "/v1/changes", body.dump());
          if (!r || r->status != 202) break;  // killed: this one was not acknowledged
          const std::lock_guard lock(mutex);
          acked[nlohmann::json::parse(r->body).at("event_id")] = body;
        }
      });
    }
    const auto count = [&] {
      const std::lock_guard lock(mutex);
      return acked.size();
    };
    const auto deadline = std::chrono::steady_clock::now() + 60s;
    while (count() < 30 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(5ms);
    // A snapshot in the middle of the burst, to recompute after the restart.
    auto c = client_on(port);
    const nlohmann::json mid = body_of(c.Get("/v1/timeline?after=14&limit=1"));
    ASSERT_EQ(mid.at("events").size(), 1u);
    slice_t = mid.at("events")[0].at("t");
    const auto slice =
        c.Get(("/v1/ilf/slice?format=exr&at=0,1,0&res=32x16&t=" + seconds_text(slice_t)).c_str());
    ASSERT_EQ(slice->status, 200) << slice->body;
    slice_before = slice->body;
    while (count() < 60 && std::chrono::steady_clock::now() < deadline)
      std::this_thread::sleep_for(1ms);
    p.signal(SIGKILL);  // mid-burst: the posters are still sending
    dead = true;
    for (auto& t : posters)
      t.join();
    ASSERT_GE(acked.size(), 60u) << p.log();
  }

  ServeProcess p(dir, ilf, db, "restart");
  const int port = p.wait_for_port(120s);
  ASSERT_GT(port, 0) << p.log();
  auto c = client_on(port);
  const nlohmann::json all = body_of(c.Get("/v1/timeline?after=0&limit=10000"));
  const auto& events = all.at("events");
  ASSERT_GE(events.size(), acked.size());  // a commit may have beaten the kill to its answer
  for (std::size_t i = 0; i < events.size(); ++i) {
    EXPECT_EQ(events[i].at("id"), static_cast<std::int64_t>(i + 1));  // total order, no gaps
    if (i > 0) {
      EXPECT_GE(events[i].at("t_ns"), events[i - 1].at("t_ns"));
    }
  }
  for (const auto& [id, body] : acked) {
    ASSERT_LE(id, static_cast<std::int64_t>(events.size()));
    EXPECT_EQ(events[id - 1].at("state"), body) << id;
    EXPECT_EQ(events[id - 1].at("source"), "http");
  }
  const auto slice =
      c.Get(("/v1/ilf/slice?format=exr&at=0,1,0&res=32x16&t=" + seconds_text(slice_t)).c_str());
  ASSERT_EQ(slice->status, 200);
  const Image a = exr_image(slice_before, dir / "a.exr"), b = exr_image(slice->body, dir / "b.exr");
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  float worst = 0.0f;
  for (std::size_t i = 0; i < a.pixels.size(); ++i) {
    const Rgb d = glm::abs(a.pixels[i] - b.pixels[i]);
    const float scale = std::max(1e-6f, max_component(a.pixels[i]));
    worst = std::max(worst, max_component(d) / scale);
  }
  EXPECT_LE(worst, 1e-5f);
  RecordProperty("slice_bit_exact", slice_before == slice->body ? "yes" : "no");
}

// A replay session waiting a minute for its next frame must not hold SIGTERM up (issue 18.10).
TEST(Serve, SigtermEndsTheServiceAtOnceWithASessionRunning) {
  const auto dir = temp_dir("serve-session");
  const auto ilf = saved_ilf(dir);
  const auto media = dir / "media";
  std::filesystem::create_directories(media);
  std::filesystem::copy_file(kRoot / "tests/data/studio_short.mkv", media / "clip.mkv");
  std::string slow = R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": [0)";
  for (int i = 1; i < 45; ++i)
    slow += ", " + std::to_string(std::int64_t{60'000'000'000} * i);
  std::ofstream(media / "clip.json") << slow << "]}";
  ServeProcess p(dir, ilf, dir / "t.sqlite", "session", {"--media-root", media.string()});
  const int port = p.wait_for_port(120s);
  ASSERT_GT(port, 0) << p.log();
  auto c = client_on(port);
  std::ifstream config(kRoot / "deploy/scenes/studio/tracking.json");
  const nlohmann::json request = {{"source", "replay://clip.mkv"},
                                  {"config", nlohmann::json::parse(config)}};
  const auto started = post_json(c, "/v1/sessions", request.dump());
  ASSERT_EQ(started->status, 201) << started->body;
  const std::string path = "/v1/sessions/" + body_of(started).at("id").get<std::string>();
  const auto deadline = std::chrono::steady_clock::now() + 30s;
  while (body_of(c.Get(path.c_str())).at("frames") < 1 &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  ASSERT_EQ(body_of(c.Get(path.c_str())).at("state"), "running");
  const auto t0 = std::chrono::steady_clock::now();
  p.signal(SIGTERM);
  const int status = p.wait_exit(30s);
  const double took = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ASSERT_NE(status, -1) << "no exit after SIGTERM\n" << p.log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status << "\n" << p.log();
  EXPECT_LT(took, 2.0) << p.log();
  RecordProperty("sigterm_seconds", std::to_string(took));
}

}  // namespace
}  // namespace tilf::server::test
