// `tilf serve` as a process: the address on stdout, a clean stop on SIGTERM, durability (kill -9
// during a burst of accepted POSTs, restart, every acknowledged event is there in order and the
// snapshots recompute identically), and the transport's hardening (issue 18) against hostile
// clients over raw loopback sockets.
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/render/image_io.hpp>

#include <algorithm>
#include <chrono>
#include <fstream>
#include <map>
#include <sstream>

#include "api_fixture.hpp"
#include "raw_http.hpp"
#include "serve_process.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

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

// ---- the hardening points against the real process (issue 18) ----------------------------

// The JSON document of a raw answer (null when it is none).
nlohmann::json raw_body(const std::string& answer) {
  const auto head_end = answer.find("\r\n\r\n");
  if (head_end == std::string::npos) return nullptr;
  return nlohmann::json::parse(answer.substr(head_end + 4), nullptr, false);
}

std::string raw_error_code(const std::string& answer) {
  const nlohmann::json j = raw_body(answer);
  if (!j.is_object() || !j.contains("error")) return "";
  return j["error"].value("code", "");
}

// body as chunks of at most 16 KiB, with the last chunk.
std::string chunked_body(const std::string& body) {
  std::string out;
  for (std::size_t at = 0; at < body.size(); at += 16384) {
    const std::size_t n = std::min<std::size_t>(16384, body.size() - at);
    char size[16];
    std::snprintf(size, sizeof size, "%zx\r\n", n);
    out += size + body.substr(at, n) + "\r\n";
  }
  return out + "0\r\n\r\n";
}

// A sample's value in Prometheus text (series is the name with its labels), or -1.
double metric_value(const std::string& text, const std::string& series) {
  const auto at = text.find("\n" + series + " ");
  if (at == std::string::npos) return -1.0;
  return std::stod(text.substr(at + series.size() + 2));
}

// One `tilf serve` with small limits and a token: every hostile request gets its refusal, the
// process keeps answering (also with 100 slow clients open), the timeline holds exactly the
// accepted changes, and SIGTERM still ends it cleanly.
TEST(Serve, HostileClientsAreRefusedAndTheProcessStaysUp) {
  using Clock = std::chrono::steady_clock;
  const auto dir = temp_dir("serve-hostile");
  const auto ilf = saved_ilf(dir);
  const std::string token = "hostile-0123456789abcdef";
  std::ofstream(dir / "token") << token << "\n";
  std::filesystem::permissions(
      dir / "token", std::filesystem::perms::owner_read | std::filesystem::perms::owner_write);
  // 256 KiB of body: the 100000-deep change (200 KB) must pass the size limit to reach the
  // parser; the request timeout outlasts the slow clients' part but not the 2 s of the token's.
  ServeProcess p(dir, ilf, dir / "t.sqlite", "hostile",
                 {"--token-file", (dir / "token").string(), "--max-body", "262144",
                  "--max-header-bytes", "4096", "--max-headers", "20", "--request-timeout", "6",
                  "--max-connections", "256", "--max-connections-per-client", "16", "--allow-host",
                  "tilf.test", "--allow-origin", "http://dashboard.test"});
  const int port = p.wait_for_port(120s);
  ASSERT_GT(port, 0) << p.log();
  auto c = client_on(port);
  const httplib::Headers auth = {{"Authorization", "Bearer " + token}};
  const std::string post = "POST /v1/changes HTTP/1.1\r\n" + host_header(port) +
                           "Content-Type: application/json\r\nAuthorization: Bearer " + token +
                           "\r\n";
  std::map<std::int64_t, nlohmann::json> accepted;  // event id → the state sent
  const auto expect_accepted = [&](const httplib::Result& r, const std::string& body) {
    ASSERT_TRUE(r) << httplib::to_string(r.error());
    ASSERT_EQ(r->status, 202) << r->body;
    accepted[body_of(r).at("event_id").get<std::int64_t>()] = nlohmann::json::parse(body);
  };
  const auto expect_health = [&] {
    const auto health = c.Get("/v1/health");
    ASSERT_TRUE(health) << httplib::to_string(health.error()) << "\n" << p.log();
    EXPECT_EQ(health->status, 200) << health->body;
  };
  expect_health();

  // Point 1: a chunked body far past --max-body (2 MiB against 256 KiB) is refused as it
  // arrives, and the connection is closed instead of read to its end.
  {
    const UniqueFd fd = connect_to(port);
    ASSERT_TRUE(send_all(fd.get(), post + "Transfer-Encoding: chunked\r\n\r\n"));
    const std::string chunk = "4000\r\n" + std::string(16384, ' ') + "\r\n";
    std::size_t sent = 0;
    for (int i = 0; i < 128 && send_all(fd.get(), chunk); ++i)
      sent += chunk.size();
    const std::string a = read_all(fd.get());
    EXPECT_EQ(status_of(a), 413) << a << "\n(sent " << sent << " bytes)";
    EXPECT_EQ(raw_error_code(a), "payload_too_large") << a;
    const auto t0 = Clock::now();
    char buf[16384];
    ssize_t n = 1;
    for (pollfd fds{fd.get(), POLLIN, 0}; n > 0 && ::poll(&fds, 1, 3000) > 0;)
      n = ::recv(fd.get(), buf, sizeof buf, 0);
    EXPECT_LE(n, 0) << "the connection is still open after the 413";
    EXPECT_LT(Clock::now() - t0, 2s);
  }
  // No length at all, 10 KB of headers, 40 header lines.
  EXPECT_EQ(raw_status(port, post + "\r\n{}"), 411);
  EXPECT_EQ(raw_status(port, "GET /v1/health HTTP/1.1\r\n" + host_header(port) +
                                 "X-Big: " + std::string(10000, 'a') + "\r\n\r\n"),
            431);
  std::string many = "GET /v1/health HTTP/1.1\r\n" + host_header(port);
  for (int i = 0; i < 40; ++i)
    many += "X-" + std::to_string(i) + ": 1\r\n";
  EXPECT_EQ(raw_status(port, many + "\r\n"), 431);

  // Point 2: JSON nested 100000 deep inside a change, chunked.
  {
    const std::string deep = R"({"lights":[{"id":"spot","x":)" + std::string(100000, '[') +
                             std::string(100000, ']') + "}]}";
    std::string a;
    EXPECT_EQ(raw_status(port,
                         post + "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n" +
                             chunked_body(deep),
                         &a),
              400)
        << a.substr(0, 400);
    EXPECT_EQ(raw_error_code(a), "invalid") << a.substr(0, 400);
    EXPECT_NE(a.find("nesting deeper than 64"), std::string::npos) << a.substr(0, 400);
    expect_health();
  }

  // Point 4: browser rules.
  const std::string change = intensity_change("spot", 0.4);
  expect_error(c.Post("/v1/changes", auth, change, "text/plain"), 415, "unsupported_media_type",
               "Content-Type");
  {
    httplib::Headers evil = auth;
    evil.emplace("Origin", "http://evil.example");
    expect_error(post_json(c, "/v1/changes", change, evil), 403, "forbidden_origin", "Origin");
    httplib::Headers allowed = auth;
    allowed.emplace("Origin", "http://dashboard.test");  // --allow-origin
    expect_accepted(post_json(c, "/v1/changes", change, allowed), change);
  }
  {
    std::string a;
    EXPECT_EQ(raw_status(port,
                         "GET /v1/lights HTTP/1.1\r\nHost: evil.example:" + std::to_string(port) +
                             "\r\n\r\n",
                         &a),
              421);
    EXPECT_EQ(raw_error_code(a), "misdirected_request") << a;
    EXPECT_EQ(raw_status(port, "GET /v1/lights HTTP/1.1\r\nHost: tilf.test:" +
                                   std::to_string(port) + "\r\nConnection: close\r\n\r\n"),
              200);  // --allow-host
  }

  // The token: checked on the head (60000 bytes announced, none sent), scheme in any case.
  {
    const UniqueFd fd = connect_to(port);
    const auto t0 = Clock::now();
    ASSERT_TRUE(send_all(fd.get(), "POST /v1/changes HTTP/1.1\r\n" + host_header(port) +
                                       "Content-Type: application/json\r\n"
                                       "Authorization: Bearer wrong-0123456789abcdef\r\n"
                                       "Content-Length: 60000\r\n\r\n"));
    const std::string a = read_all(fd.get(), 3000ms);
    const auto took = Clock::now() - t0;
    EXPECT_EQ(status_of(a), 401) << a;
    EXPECT_EQ(raw_error_code(a), "unauthorized") << a;
    EXPECT_NE(a.find("WWW-Authenticate: Bearer"), std::string::npos) << a;
    EXPECT_LT(took, 2s);
    const std::string other = intensity_change("spot", 0.45);
    expect_accepted(post_json(c, "/v1/changes", other, {{"Authorization", "bEaReR " + token}}),
                    other);
  }

  // A time past what int64 nanoseconds hold (0 ≤ t ≤ 9.2e9 s).
  expect_error(post_json(c, "/v1/changes",
                         R"({"t": 9.3e9, "lights": [{"id": "spot", "intensity": 0.6}]})", auth),
               400, "invalid", "t");

  // Point 3: 100 slow clients from 10 addresses, a header byte now and then; health and POSTs
  // still answer quickly.
  std::vector<UniqueFd> slow;
  for (int i = 0; i < 100; ++i) {
    UniqueFd fd = connect_to(port, "127.0.1." + std::to_string(1 + i % 10));
    ASSERT_TRUE(fd) << i;
    ASSERT_TRUE(send_all(fd.get(), "GET /v1/health HTTP/1.1\r\nX-Slow: "));
    slow.push_back(std::move(fd));
  }
  double open = 0.0;
  for (const auto end = Clock::now() + 5s; open < 100.0 && Clock::now() < end;) {
    const auto m = c.Get("/v1/metrics");
    ASSERT_TRUE(m);
    open = metric_value(m->body, "tilf_http_connections_open");
    if (open < 100.0) std::this_thread::sleep_for(20ms);
  }
  ASSERT_GE(open, 100.0) << "slow clients not all accepted";
  c.set_keep_alive(true);
  std::vector<double> ms;
  for (int i = 0; i < 60; ++i) {
    for (int k = i; k < 100; k += 60)
      send_all(slow[k].get(), "a");  // a byte from some of them between requests
    const std::string body = intensity_change("spot", 0.2 + i * 0.01);
    const auto t0 = Clock::now();
    const auto r = i % 3 == 2 ? post_json(c, "/v1/changes", body, auth) : c.Get("/v1/health");
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    ASSERT_TRUE(r) << i << ": " << httplib::to_string(r.error()) << "\n" << p.log();
    if (i % 3 == 2) {
      expect_accepted(r, body);
    } else {
      ASSERT_EQ(r->status, 200) << r->body;
    }
  }
  std::sort(ms.begin(), ms.end());
  const double p99 = ms[static_cast<std::size_t>(0.99 * static_cast<double>(ms.size() - 1))];
  std::printf(
      "[ metric ] tilf serve: health/POST latency with 100 slow clients: p50 %.2f ms, p99 %.2f "
      "ms\n",
      ms[ms.size() / 2], p99);
  EXPECT_LT(p99, 100.0);
  const std::string metrics = c.Get("/v1/metrics")->body;
  EXPECT_GE(metric_value(metrics, "tilf_http_connections_open"), 101.0);  // the slow ones stay

  // --max-connections-per-client: the 17th connection from one address is refused.
  {
    std::vector<UniqueFd> held;
    for (int i = 0; i < 16; ++i)
      held.push_back(connect_to(port, "127.0.2.1"));
    std::this_thread::sleep_for(50ms);
    const UniqueFd extra = connect_to(port, "127.0.2.1");
    const std::string a = read_all(extra.get(), 2000ms);
    EXPECT_EQ(status_of(a), 503) << a;
    EXPECT_EQ(raw_error_code(a), "too_many_connections") << a;
  }

  // The timeline holds exactly the accepted changes, and the refusals were counted.
  const nlohmann::json timeline = body_of(c.Get("/v1/timeline?after=0&limit=10000"));
  ASSERT_TRUE(timeline.contains("events")) << timeline.dump();
  std::map<std::int64_t, nlohmann::json> stored;
  for (const nlohmann::json& e : timeline.at("events"))
    stored[e.at("id").get<std::int64_t>()] = e.at("state");
  EXPECT_EQ(stored, accepted);
  EXPECT_EQ(accepted.size(), 22u);
  EXPECT_EQ(body_of(c.Get("/v1/health")).at("events"), accepted.size());
  const std::string counted = c.Get("/v1/metrics")->body;
  for (const char* code :
       {"payload_too_large", "length_required", "header_too_large", "unsupported_media_type",
        "forbidden_origin", "misdirected_request", "unauthorized", "too_many_connections"}) {
    EXPECT_GE(metric_value(counted, "tilf_http_refused_total{code=\"" + std::string(code) + "\"}"),
              1.0)
        << code << "\n"
        << counted.substr(counted.find("tilf_http_refused_total"), 800);
  }

  // SIGTERM with the slow clients still connected: a clean exit.
  const auto t0 = Clock::now();
  p.signal(SIGTERM);
  const int status = p.wait_exit(30s);
  const double took = std::chrono::duration<double>(Clock::now() - t0).count();
  ASSERT_NE(status, -1) << "no exit after SIGTERM\n" << p.log();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status << "\n" << p.log();
  EXPECT_NE(p.log().find("stopped; " + std::to_string(accepted.size()) + " events"),
            std::string::npos)
      << p.log();
  EXPECT_LT(took, 5.0) << p.log();
  RecordProperty("sigterm_seconds", std::to_string(took));
}

}  // namespace
}  // namespace tilf::server::test
