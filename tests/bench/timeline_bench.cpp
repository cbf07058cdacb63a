// The timeline's cost against its length (issue 22): with 10^3, 10^5 and 10^6 events stored,
// the time to append a change (validated, durable: one SQLite sync each), to answer the
// snapshot at a random past t (the state at its version from the nearest checkpoint, then the
// DCP's prediction), to read a page of GET /v1/timeline at a random id, and to restart (open
// the timeline and have the latest snapshot). Each must stay within 2x of its figure at 10^3.
// RSS (VmRSS, VmHWM) is printed after each restart. replay_ms is restart_ms without the DCP
// precompute (which depends on the ILF, not the timeline): a few ms at every size, too small
// for a ratio, so the check compares whole restarts. The small studio ILF of the server
// tests; the timelines are filled straight into SQLite (batched), and their first open writes the
// checkpoints, as it does for a timeline stored before checkpoints were.
//
//   bench_timeline [--sizes 1000,100000,1000000] [--posts 200] [--reads 200]
#include <tilf/server/sqlite_timeline.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <random>
#include <sstream>
#include <string>

#include "../server/studio_capture.hpp"
#include "rss.hpp"

namespace {

using namespace tilf;
using namespace tilf::server;
using Clock = std::chrono::steady_clock;
using bench::memory;

constexpr std::int64_t kStartNs = 1'700'000'000'000'000'000;  // the first event's time
constexpr std::int64_t kStepNs = 100'000'000;                 // 10 changes a second

double ms_since(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1,
                    static_cast<std::size_t>(p * static_cast<double>(v.size() - 1) + 0.5))];
}

// Change k: one of the studio's lights to an intensity that differs from change k - 3's.
nlohmann::json bench_change(std::int64_t k) {
  static const char* lights[] = {"spot", "panel1", "panel2"};
  return {{"lights",
           {{{"id", lights[k % 3]}, {"intensity", 0.05 + static_cast<double>(k % 997) * 1e-3}}}}};
}

// n events straight into SQLite, 10^4 a transaction.
void fill(Timeline& timeline, std::int64_t n) {
  for (std::int64_t k = 0; k < n;) {
    std::vector<std::uint64_t> tickets;
    for (const std::int64_t end = std::min(n, k + 10'000); k < end; ++k)
      tickets.push_back(timeline.stage(kStartNs + k * kStepNs, "bench", bench_change(k)));
    for (const std::uint64_t t : tickets)
      timeline.commit(t);
  }
}

struct Figures {
  std::int64_t events = 0;
  double first_open_s = 0, restart_ms = 0, replay_ms = 0;
  double append_p50 = 0, append_p99 = 0, at_p50 = 0, at_p99 = 0, page_p50 = 0, page_p99 = 0;
  std::string rss, rss_after_posts;
};

std::unique_ptr<TemporalIlf> open_latest(Timeline& timeline, const TemporalIlfOptions& options) {
  const test::StudioCapture& c = test::studio();
  auto t =
      std::make_unique<TemporalIlf>(c.room, c.ilf, current_light_state(c.room), timeline, options);
  t->wait_applied(timeline.last_id(), std::chrono::minutes(5));
  return t;
}

Figures measure(std::int64_t n, int posts, int reads, const std::filesystem::path& dir) {
  const std::filesystem::path db = dir / ("timeline-" + std::to_string(n) + ".sqlite");
  TemporalIlfOptions options;
  options.dcp.upoints = 512;
  Figures f;
  f.events = n;
  {
    SqliteTimeline timeline(db);
    fill(timeline, n);
    const auto t0 = Clock::now();
    open_latest(timeline, options);  // writes the checkpoints
    f.first_open_s = ms_since(t0) * 1e-3;
  }
  SqliteTimeline timeline(db);
  const auto t0 = Clock::now();
  const std::unique_ptr<TemporalIlf> temporal = open_latest(timeline, options);
  f.restart_ms = ms_since(t0);
  // Without the DCP precompute, which depends on the ILF alone: the timeline's part.
  f.replay_ms = f.restart_ms - temporal->precompute_report().seconds * 1e3;
  f.rss = memory();

  std::mt19937_64 rng(n);
  std::vector<double> append, at, page;
  const std::int64_t end_ns = kStartNs + n * kStepNs;
  for (int k = 0; k < posts; ++k) {
    Change change = parse_change(bench_change(n + k));
    change.t_ns = end_ns + k * kStepNs;
    const auto a0 = Clock::now();
    temporal->post(change, "bench");
    append.push_back(ms_since(a0));
  }
  temporal->wait_applied(n + posts, std::chrono::minutes(1));
  f.rss_after_posts = memory();
  // Pages start where a whole page of 1000 follows, so that every size reads as many rows.
  std::uniform_int_distribution<std::int64_t> past(kStartNs, end_ns),
      id(0, std::max<std::int64_t>(n - 1000, 0));
  for (int k = 0; k < reads; ++k) {
    const auto r0 = Clock::now();
    temporal->at(past(rng));
    at.push_back(ms_since(r0));
    const auto p0 = Clock::now();
    timeline.after(id(rng), 1000);  // a page of GET /v1/timeline?after=
    page.push_back(ms_since(p0));
  }
  f.append_p50 = percentile(append, 0.5), f.append_p99 = percentile(append, 0.99);
  f.at_p50 = percentile(at, 0.5), f.at_p99 = percentile(at, 0.99);
  f.page_p50 = percentile(page, 0.5), f.page_p99 = percentile(page, 0.99);
  return f;
}

std::vector<std::int64_t> parse_sizes(const std::string& text) {
  std::vector<std::int64_t> out;
  std::istringstream in(text);
  for (std::string part; std::getline(in, part, ',');)
    out.push_back(std::stoll(part));
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::int64_t> sizes{1000, 100'000, 1'000'000};
  int posts = 200, reads = 200;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string key = argv[i], value = argv[i + 1];
    if (key == "--sizes") {
      sizes = parse_sizes(value);
    } else if (key == "--posts") {
      posts = std::stoi(value);
    } else if (key == "--reads") {
      reads = std::stoi(value);
    } else {
      std::fprintf(stderr, "bench_timeline: unknown option %s\n", key.c_str());
      return 2;
    }
  }
  test::studio();
  std::printf("start (studio ILF built): %s\n", memory().c_str());
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "tilf-bench-timeline";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::printf("%9s %8s %10s %9s %9s %9s %8s %8s %8s %8s  %s\n", "events", "first_s", "restart_ms",
              "replay_ms", "post_p50", "post_p99", "at_p50", "at_p99", "page_p50", "page_p99",
              "after restart (ms, RSS)");
  std::vector<Figures> all;
  for (const std::int64_t n : sizes) {
    const Figures f = measure(n, posts, reads, dir);
    std::printf("%9lld %8.2f %10.1f %9.1f %9.3f %9.3f %8.3f %8.3f %8.3f %8.3f  %s\n",
                static_cast<long long>(f.events), f.first_open_s, f.restart_ms, f.replay_ms,
                f.append_p50, f.append_p99, f.at_p50, f.at_p99, f.page_p50, f.page_p99,
                f.rss.c_str());
    std::fflush(stdout);
    std::printf("%9s after %d more versions: %s\n", "", posts, f.rss_after_posts.c_str());
    all.push_back(f);
  }
  std::filesystem::remove_all(dir);
  // The largest timeline against each smaller one.
  bool within = true;
  const Figures& b = all.back();
  const auto ratio = [](double x, double y) { return y > 0 ? x / y : 0.0; };
  for (std::size_t k = 0; k + 1 < all.size(); ++k) {
    const Figures& a = all[k];
    const double worst =
        std::max({ratio(b.restart_ms, a.restart_ms), ratio(b.append_p99, a.append_p99),
                  ratio(b.at_p99, a.at_p99), ratio(b.page_p99, a.page_p99)});
    within = within && worst <= 2.0;
    std::printf(
        "%lld vs %lld events: restart x%.2f, post p50 x%.2f p99 x%.2f, at(t) p50 x%.2f "
        "p99 x%.2f, page p50 x%.2f p99 x%.2f: %s\n",
        static_cast<long long>(b.events), static_cast<long long>(a.events),
        ratio(b.restart_ms, a.restart_ms), ratio(b.append_p50, a.append_p50),
        ratio(b.append_p99, a.append_p99), ratio(b.at_p50, a.at_p50), ratio(b.at_p99, a.at_p99),
        ratio(b.page_p50, a.page_p50), ratio(b.page_p99, a.page_p99),
        worst <= 2.0 ? "within 2x" : "NOT within 2x");
  }
  return within ? 0 : 1;
}
