// The service's HTTP budget (DESIGN.md §8: POST light change p99 <= 5 ms at 500 req/s, nothing
// lost): POST /v1/changes on loopback at increasing open-loop rates (latency measured from each
// request's scheduled send time, so a stall counts against every request it delays), the
// closed-loop maximum, and SSE fan-out of changes to many stream clients. Real SQLite timeline
// (WAL, full sync per event) in a temp dir, the small studio ILF of the server tests. Last,
// the preview frame latency: GET /v1/frames (640x360, 1 spp, PNG, the studio objects, the
// default camera) at a fresh version (its materialisation included) and at a cached one.
//
//   bench_http [--rates 100,250,500,1000,2000] [--seconds 3] [--clients 8] [--streams 100]
//              [--db :memory:]   (no fsync: what the service costs without the disk)
//              [--db postgresql://user@host/db]  (the shared store; then also frames per
//                                 second served by 1 and by 2 replicas on this machine, each
//                                 replica a TemporalIlf + ApiService of its own on the database,
//                                 for --replica-seconds, default 5; 0 skips it)
//              [--frames 5]      (fresh versions to time; 0: no frames)
//              [--ilf room.tilf] (a built ILF and the scene it records instead, DCP at its
//                                 default UPoints unless --upoints; RSS is printed beside the
//                                 file's size at start and after the frames' versions)
// Exits 1 when the budget at 500 req/s is not met or a stream missed a change.
// Memory as `tilf serve` holds it (issue 22), without the POST and SSE phases:
//   bench_http --ilf out/studio/room.tilf --rates '' --streams 0 --frames 5
#include <httplib.h>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/api_service.hpp>
#include <tilf/server/heap.hpp>
#include <tilf/server/timeline.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <sstream>
#include <thread>

#include "../server/studio_capture.hpp"
#include "rss.hpp"

namespace {

using namespace tilf;
using namespace tilf::server;
using Clock = std::chrono::steady_clock;

double wall_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const std::size_t i = std::min(v.size() - 1, static_cast<std::size_t>(p * (v.size() - 1) + 0.5));
  return v[i];
}

httplib::Client client(int port) {
  httplib::Client c("127.0.0.1", port);
  c.set_tcp_nodelay(true);
  c.set_keep_alive(true);
  c.set_read_timeout(10, 0);
  return c;
}

std::string change_body(std::uint64_t n) {
  static const char* lights[] = {"spot", "panel1", "panel2"};
  return R"({"lights": [{"id": ")" + std::string(lights[n % 3]) + R"(", "intensity": )" +
         std::to_string(0.05 + static_cast<double>(n % 1000) * 1e-3) + "}]}";
}

struct PhaseResult {
  std::size_t sent = 0, ok = 0;
  std::vector<double> latency_ms;
  std::vector<std::int64_t> ids;
  double seconds = 0.0;
};

// Open loop at `rate` (0: closed loop, each client back to back) for `seconds`.
PhaseResult post_phase(int port, double rate, double seconds, int clients,
                       std::atomic<std::uint64_t>& counter) {
  PhaseResult out;
  std::mutex mutex;
  std::vector<std::thread> threads;
  const Clock::time_point start = Clock::now() + std::chrono::milliseconds(50);
  const Clock::time_point end =
      start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
  for (int k = 0; k < clients; ++k) {
    threads.emplace_back([&, k] {
      auto c = client(port);
      std::vector<double> lat;
      std::vector<std::int64_t> ids;
      std::size_t sent = 0;
      for (std::uint64_t i = 0;; ++i) {
        Clock::time_point scheduled = Clock::now();
        if (rate > 0.0) {
          scheduled =
              start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(
                          (static_cast<double>(i) * clients + k) / rate));
          if (scheduled >= end) break;
          std::this_thread::sleep_until(scheduled);
        } else if (scheduled >= end) {
          break;
        } else if (scheduled < start) {
          std::this_thread::sleep_until(start);
          scheduled = Clock::now();
        }
        ++sent;
        const auto r = c.Post("/v1/changes", change_body(counter++), "application/json");
        const double ms =
            std::chrono::duration<double, std::milli>(Clock::now() - scheduled).count();
        if (r && r->status == 202) {
          lat.push_back(ms);
          ids.push_back(nlohmann::json::parse(r->body).at("event_id").get<std::int64_t>());
        }
      }
      const std::lock_guard lock(mutex);
      out.sent += sent;
      out.ok += lat.size();
      out.latency_ms.insert(out.latency_ms.end(), lat.begin(), lat.end());
      out.ids.insert(out.ids.end(), ids.begin(), ids.end());
    });
  }
  for (auto& t : threads)
    t.join();
  out.seconds = std::chrono::duration<double>(Clock::now() - start).count();
  return out;
}

// Every acknowledged id is on the timeline with the state that was sent (durable).
std::size_t lost_events(const Timeline& timeline, const std::vector<std::int64_t>& ids) {
  std::size_t lost = 0;
  for (const std::int64_t id : ids) {
    const auto e = timeline.after(id - 1, 1);
    if (e.empty() || e.front().id != id) ++lost;
  }
  return lost;
}

struct Args {
  std::vector<double> rates = {100, 250, 500, 1000, 2000};
  double seconds = 3.0;
  int clients = 8;
  int streams = 100;
  int upoints = 0;  // 0: 1024 on the test studio, the DCP's default on --ilf
  int frames = 5;
  double replica_seconds = 5.0;
  std::string db;   // default: a file in the temp dir
  std::string ilf;  // default: the server tests' small studio
};

Args parse_args(int argc, char** argv) {
  Args a;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--rates") {
      a.rates.clear();
      std::stringstream ss(value);
      std::string part;
      while (std::getline(ss, part, ','))
        a.rates.push_back(std::stod(part));
    } else if (key == "--seconds") {
      a.seconds = std::stod(value);
    } else if (key == "--clients") {
      a.clients = std::stoi(value);
    } else if (key == "--streams") {
      a.streams = std::stoi(value);
    } else if (key == "--db") {
      a.db = value;
    } else if (key == "--upoints") {
      a.upoints = std::stoi(value);
    } else if (key == "--frames") {
      a.frames = std::stoi(value);
    } else if (key == "--replica-seconds") {
      a.replica_seconds = std::stod(value);
    } else if (key == "--ilf") {
      a.ilf = value;
    } else {
      throw std::invalid_argument("unknown option " + key);
    }
  }
  return a;
}

// Preview frames: per round one change (a new version), then the frame at it (the first
// request materialises the version's table) and again (cached).
void frame_latency(ApiService& api, TemporalIlf& temporal, int rounds,
                   std::atomic<std::uint64_t>& counter) {
  auto c = client(api.port());
  c.set_read_timeout(60, 0);
  const char* path = "/v1/frames?width=640&height=360&spp=1&format=png";
  const auto get = [&](std::int64_t version) {
    const Clock::time_point t0 = Clock::now();
    const auto r = c.Get(path);
    const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
    if (!r || r->status != 200 || r->get_header_value("X-Tilf-Version") != std::to_string(version))
      throw std::runtime_error("GET /v1/frames failed");
    return ms;
  };
  std::vector<double> fresh, cached;
  temporal.wait_applied(temporal.stats().events, std::chrono::seconds(30));
  for (int i = 0; i < 2; ++i)
    get(temporal.latest().version);  // warm-up: connection, the version after the POST phases
  const FrameStats before = api.frames().stats();
  for (int i = 0; i < rounds; ++i) {
    const auto r = c.Post("/v1/changes", change_body(counter++), "application/json");
    if (!r || r->status != 202) throw std::runtime_error("POST /v1/changes failed");
    const std::int64_t version = nlohmann::json::parse(r->body).at("version").get<std::int64_t>();
    temporal.wait_applied(version, std::chrono::seconds(30));
    fresh.push_back(get(version));
    for (int k = 0; k < 3; ++k)
      cached.push_back(get(version));
  }
  const FrameStats after = api.frames().stats();
  const auto built = after.materializations - before.materializations;
  std::printf(
      "preview frame 640x360 1 spp PNG (camera '%s', %zu objects): fresh version p50 %.1f ms "
      "(max %.1f, %d versions; materialisation %.1f ms each), cached version p50 %.1f ms "
      "(max %.1f); render alone %.1f ms per frame\n",
      api.frames().default_camera().c_str(), api.frames().objects().scene.surfaces.size(),
      percentile(fresh, 0.5), *std::max_element(fresh.begin(), fresh.end()), rounds,
      built > 0 ? (after.materialize_seconds - before.materialize_seconds) / built * 1e3 : 0.0,
      percentile(cached, 0.5), *std::max_element(cached.begin(), cached.end()),
      (after.render_seconds - before.render_seconds) / (after.frames - before.frames) * 1e3);
}

// Frames per second that `clients` clients get back to back from the replicas (round robin),
// each a 320x180 PNG at 4 spp of the latest version, and the mean render time per frame.
std::pair<double, double> replica_throughput(const std::vector<ApiService*>& replicas,
                                             double seconds, int clients) {
  std::atomic<std::uint64_t> served{0};
  std::atomic<bool> failed{false};
  double render_seconds = 0.0;
  std::uint64_t rendered = 0;
  for (ApiService* r : replicas) {
    render_seconds -= r->frames().stats().render_seconds;
    rendered -= r->frames().stats().frames;
  }
  const Clock::time_point end = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                                   std::chrono::duration<double>(seconds));
  std::vector<std::thread> threads;
  for (int k = 0; k < clients; ++k) {
    threads.emplace_back([&, k] {
      auto c = client(replicas[static_cast<std::size_t>(k) % replicas.size()]->port());
      c.set_read_timeout(60, 0);
      while (Clock::now() < end) {
        const auto r = c.Get("/v1/frames?width=320&height=180&spp=4&format=png");
        if (r && r->status == 200) {
          ++served;
        } else if (!r || r->status != 503) {  // 503: the replica's render queue is full
          failed = true;
          return;
        }
      }
    });
  }
  for (auto& t : threads)
    t.join();
  if (failed) throw std::runtime_error("GET /v1/frames failed on a replica");
  for (ApiService* r : replicas) {
    render_seconds += r->frames().stats().render_seconds;
    rendered += r->frames().stats().frames;
  }
  return {static_cast<double>(served) / seconds,
          rendered > 0 ? render_seconds / static_cast<double>(rendered) * 1e3 : 0.0};
}

// The ILF served and its room: a built file with the scene it records, or the test studio.
struct Served {
  std::shared_ptr<const ilf::Ilf> ilf;
  Scene room;
  LightState captured;
  std::uintmax_t file_bytes = 0;  // 0: built in memory
};

Served served(const Args& args) {
  if (args.ilf.empty()) {
    const test::StudioCapture& c = test::studio();
    return {c.ilf, c.room, current_light_state(c.room), 0};
  }
  Served s;
  s.ilf = std::make_shared<const ilf::Ilf>(ilf::load_ilf(args.ilf));
  const auto scene = ilf::recorded_scene_path(*s.ilf);
  if (!scene) throw std::invalid_argument(args.ilf + " does not record its scene");
  s.room = load_scene(*scene);
  s.captured = ilf::capture_light_state(*s.ilf, s.room);
  s.file_bytes = std::filesystem::file_size(args.ilf);
  return s;
}

std::string file_size(const Served& s) {
  return s.file_bytes > 0 ? std::to_string(s.file_bytes >> 20) + " MB .tilf" : "test studio";
}

}  // namespace

int main(int argc, char** argv) {
  const Args args = parse_args(argc, argv);
  map_large_blocks();                             // as tilf serve
  const double before_mb = bench::resident_mb();  // the process without a light field
  const Served capture = served(args);
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "tilf-bench-http";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const std::string db = args.db.empty() ? (dir / "timeline.sqlite").string() : args.db;
  const std::unique_ptr<Timeline> store = open_timeline(db);
  Timeline& timeline = *store;
  TemporalIlfOptions topts;
  if (args.upoints > 0 || args.ilf.empty())
    topts.dcp.upoints = args.upoints > 0 ? args.upoints : 1024;
  TemporalIlf temporal(capture.room, capture.ilf, capture.captured, timeline, topts);
  ApiOptions options;
  options.http.threads = 8;  // as `tilf serve`
  options.max_streams = static_cast<std::size_t>(std::max(args.streams, 1)) + 8;
  // Every client here is 127.0.0.1: the streams and the posters must fit under the per-address
  // limit (64 by default), or the posts past it get 503 and the streams wait for them forever.
  options.http.max_connections_per_client =
      options.max_streams + static_cast<std::size_t>(std::max(args.clients, 4)) + 8;
  options.heartbeat = std::chrono::milliseconds(1000);
  options.frames.objects = test::kRoot / "deploy/scenes/studio/objects.json";
  ApiService api(temporal, options);
  const int port = api.port();
  std::atomic<std::uint64_t> counter{0};
  const double file_mb = static_cast<double>(capture.file_bytes) / (1 << 20);
  const auto added = [&](double caches_mb) {  // what the light field added, over the file
    const double mb = bench::resident_mb() - before_mb - caches_mb;
    char ratio[48] = "";
    if (file_mb > 0.0) std::snprintf(ratio, sizeof ratio, " = %.2fx the .tilf", mb / file_mb);
    return std::string(ratio);
  };
  std::printf(
      "RSS at start (%s, %d UPoints): %s; %.0f MB before loading, the ILF and DCP added "
      "%.0f MB%s\n",
      file_size(capture).c_str(), topts.dcp.upoints, bench::memory().c_str(), before_mb,
      bench::resident_mb() - before_mb, added(0.0).c_str());
  std::printf("POST /v1/changes on 127.0.0.1, %d clients, %.1f s per rate, %s %s\n", args.clients,
              args.seconds, timeline.shared() ? "PostgreSQL" : "SQLite", timeline.name().c_str());
  std::printf("%10s %8s %8s %6s %10s %8s %8s %8s %8s\n", "rate", "sent", "ok", "lost", "achieved",
              "p50_ms", "p90_ms", "p99_ms", "max_ms");
  post_phase(port, 200, 0.5, args.clients, counter);  // warm-up: connections, caches
  bool budget_met = true, streams_complete = true;
  for (const double rate : args.rates) {
    const PhaseResult r = post_phase(port, rate, args.seconds, args.clients, counter);
    const std::size_t lost = (r.sent - r.ok) + lost_events(timeline, r.ids);
    const double p99 = percentile(r.latency_ms, 0.99);
    std::printf(
        "%10.0f %8zu %8zu %6zu %10.1f %8.3f %8.3f %8.3f %8.3f\n", rate, r.sent, r.ok, lost,
        static_cast<double>(r.ok) / r.seconds, percentile(r.latency_ms, 0.5),
        percentile(r.latency_ms, 0.9), p99,
        r.latency_ms.empty() ? 0.0 : *std::max_element(r.latency_ms.begin(), r.latency_ms.end()));
    if (rate == 500 && (p99 > 5.0 || lost > 0)) budget_met = false;
  }
  {
    const PhaseResult r = post_phase(port, 0, args.seconds, 4, counter);
    std::printf("%10s %8zu %8zu %6zu %10.1f %8.3f %8.3f %8.3f %8s  (4 clients back to back)\n",
                "max", r.sent, r.ok, (r.sent - r.ok) + lost_events(timeline, r.ids),
                static_cast<double>(r.ok) / r.seconds, percentile(r.latency_ms, 0.5),
                percentile(r.latency_ms, 0.9), percentile(r.latency_ms, 0.99), "");
  }
  std::printf("budget (DESIGN.md §8) p99 <= 5 ms at 500 req/s, nothing lost: %s\n",
              budget_met ? "met" : "NOT met");
  temporal.wait_applied(temporal.stats().events, std::chrono::seconds(30));
  std::printf("RSS after the posts (%lld events, snapshots cached %.0f MB): %s\n",
              static_cast<long long>(temporal.stats().events),
              static_cast<double>(temporal.stats().snapshot_cache_bytes) / (1 << 20),
              bench::memory().c_str());

  // SSE fan-out: streams open, then changes at 100/s; delivery latency = arrival at each
  // client - the server's acceptance time of the event (same machine clock).
  if (args.streams > 0) {
    constexpr int kEvents = 200;
    const std::int64_t first = timeline.last_id() + 1, last = first + kEvents - 1;
    std::mutex mutex;
    std::vector<double> delivery_ms;
    std::atomic<int> complete{0}, connected{0}, refused{0}, finished{0};
    std::atomic<bool> abandoned{false};  // a stream still short of its events gives up
    std::vector<std::thread> readers;
    for (int k = 0; k < args.streams; ++k) {
      readers.emplace_back([&, k] {
        httplib::Client c("127.0.0.1", port);
        c.set_read_timeout(30, 0);
        std::string buffer;
        std::vector<double> lat;
        std::int64_t expected = first;
        bool in_order = true;
        c.Get(
            "/v1/timeline/stream?after=" + std::to_string(first - 1),
            [&](const httplib::Response& r) {
              ++(r.status == 200 ? connected : refused);  // refused (503): incomplete
              return r.status == 200;
            },
            [&](const char* data, std::size_t n) {
              buffer.append(data, n);
              for (auto end = buffer.find("\n\n"); end != std::string::npos;
                   end = buffer.find("\n\n")) {
                const std::string block = buffer.substr(0, end);
                buffer.erase(0, end + 2);
                if (block.find("event: change") == std::string::npos) continue;
                const auto d = block.find("data: ");
                const nlohmann::json ev = nlohmann::json::parse(block.substr(d + 6));
                in_order = in_order && ev.at("id").get<std::int64_t>() == expected;
                ++expected;
                lat.push_back((wall_seconds() - ev.at("received").get<double>()) * 1e3);
              }
              return expected <= last && !abandoned;  // heartbeats call it every second
            });
        (void)k;
        ++finished;
        const std::lock_guard lock(mutex);
        if (in_order && expected == last + 1) ++complete;
        delivery_ms.insert(delivery_ms.end(), lat.begin(), lat.end());
      });
    }
    const auto wait_end = Clock::now() + std::chrono::seconds(30);
    while (connected + refused < args.streams && Clock::now() < wait_end)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    const PhaseResult posts = post_phase(port, 100, kEvents / 100.0, 2, counter);
    // A stream that misses a change would wait for it forever: 10 s after the posts, the
    // streams still open are counted as incomplete.
    const auto give_up = Clock::now() + std::chrono::seconds(10);
    while (finished < args.streams && Clock::now() < give_up)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    abandoned = true;
    for (auto& t : readers)
      t.join();
    std::printf(
        "SSE fan-out: %d streams (%d connected), %zu changes at 100/s: %d/%d clients got every "
        "change in order; delivery p50 %.3f ms, p99 %.3f ms, max %.3f ms; POST p99 meanwhile "
        "%.3f ms\n",
        args.streams, connected.load(), posts.ok, complete.load(), args.streams,
        percentile(delivery_ms, 0.5), percentile(delivery_ms, 0.99),
        delivery_ms.empty() ? 0.0 : *std::max_element(delivery_ms.begin(), delivery_ms.end()),
        percentile(posts.latency_ms, 0.99));
    streams_complete = complete == args.streams;
  }
  if (args.frames > 0) {
    frame_latency(api, temporal, args.frames, counter);
    const FrameStats frames = api.frames().stats();
    const double tables_mb =
        static_cast<double>(frames.cached_bytes + static_cast<std::size_t>(frames.scene_bytes)) /
        (1 << 20);
    const double snapshots_mb =
        static_cast<double>(temporal.stats().snapshot_cache_bytes) / (1 << 20);
    std::printf(
        "RSS after %d fresh versions rendered (%s, %zu versions cached): %s; the caches "
        "hold %.0f MB (tables and their object scenes %.0f, snapshots %.0f of --snapshot-cache "
        "%zu); without "
        "them the ILF and DCP hold %.0f MB%s\n",
        args.frames, file_size(capture).c_str(), options.frames.cache, bench::memory().c_str(),
        tables_mb + snapshots_mb, tables_mb, snapshots_mb, topts.snapshot_cache,
        bench::resident_mb() - before_mb - tables_mb - snapshots_mb,
        added(tables_mb + snapshots_mb).c_str());
  }
  if (timeline.shared() && args.replica_seconds > 0.0) {
    // A second replica on the same database, in this process: the cores are the machine's.
    const std::unique_ptr<Timeline> second_store = open_timeline(db);
    TemporalIlf second(capture.room, capture.ilf, capture.captured, *second_store, topts);
    ApiService second_api(second, options);
    second.wait_applied(timeline.last_id(), std::chrono::seconds(60));
    constexpr int kClients = 4;
    const auto [one, one_ms] = replica_throughput({&api}, args.replica_seconds, kClients);
    const auto [two, two_ms] =
        replica_throughput({&api, &second_api}, args.replica_seconds, kClients);
    std::printf(
        "frames 320x180 4 spp PNG, %d clients back to back for %.1f s: 1 replica %.2f frames/s "
        "(render %.1f ms per frame), 2 replicas %.2f frames/s (render %.1f ms per frame); ratio "
        "%.2f on %u cores\n",
        kClients, args.replica_seconds, one, one_ms, two, two_ms, two / one,
        std::thread::hardware_concurrency());
    second_api.stop();
  }
  const TemporalStats s = temporal.stats();
  std::printf("timeline %lld events; DCP runs %llu, coalesced %llu\n",
              static_cast<long long>(s.events), static_cast<unsigned long long>(s.dcp_runs),
              static_cast<unsigned long long>(s.coalesced));
  api.stop();
  return budget_met && streams_complete ? 0 : 1;
}
