// `tilf serve`: the service (DESIGN.md §1, §7; docs/api.md): a captured ILF, its durable
// timeline replayed, the DCP worker, and the HTTP API until SIGINT or SIGTERM.
#include <pthread.h>
#include <spdlog/spdlog.h>
#include <sys/resource.h>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/api_service.hpp>
#include <tilf/server/heap.hpp>
#include <tilf/server/temporal_ilf.hpp>
#include <tilf/server/timeline.hpp>

#include <charconv>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct ServeArgs {
  std::string scene, ilf, objects, db = "timeline.sqlite", bind = "127.0.0.1:8080", token_file;
  server::ApiOptions api;
  server::TemporalIlfOptions temporal;
};

// "host:port", "[v6]:port"; port 0 picks a free one.
std::pair<std::string, int> parse_bind(const std::string& text) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0)
    throw std::invalid_argument("--bind: expected host:port, got '" + text + "'");
  std::string host = text.substr(0, colon);
  if (host.size() > 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  const std::string port_text = text.substr(colon + 1);
  int port = -1;
  const auto [ptr, ec] =
      std::from_chars(port_text.data(), port_text.data() + port_text.size(), port);
  if (ec != std::errc() || ptr != port_text.data() + port_text.size() || port < 0 || port > 65535)
    throw std::invalid_argument("--bind: '" + port_text + "' is not a port (0-65535)");
  return {host, port};
}

// The token file's single word. Refused when shorter than 16 bytes (guessable); a warning
// when other users may read it.
std::string read_token(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("--token-file: cannot open " + path.string());
  std::string token((std::istreambuf_iterator<char>(in)), {});
  const auto last = token.find_last_not_of(" \t\r\n");
  token.erase(last == std::string::npos ? 0 : last + 1);  // editors add a newline
  token.erase(0, token.find_first_not_of(" \t\r\n"));
  if (token.empty()) throw std::runtime_error("--token-file: " + path.string() + " is empty");
  if (token.find_first_of(" \t\r\n") != std::string::npos)
    throw std::runtime_error("--token-file: the token must be one word");
  if (token.size() < 16)
    throw std::runtime_error("--token-file: the token must be at least 16 bytes long");
  using std::filesystem::perms;
  const perms p = std::filesystem::status(path).permissions();
  if ((p & (perms::group_read | perms::others_read)) != perms::none) {
    spdlog::warn("--token-file: {} is readable by other users (chmod 600 it)", path.string());
  }
  return token;
}

// Each connection is a descriptor: let the service use as many as the hard limit allows.
void raise_file_limit() {
  rlimit limit{};
  if (::getrlimit(RLIMIT_NOFILE, &limit) == 0 && limit.rlim_cur < limit.rlim_max) {
    limit.rlim_cur = limit.rlim_max;
    ::setrlimit(RLIMIT_NOFILE, &limit);
  }
}

// The timeline --db names, opened before the slow load so that a bad URL or an unreachable
// database is reported at once, by the option's name.
std::unique_ptr<server::Timeline> open_db(const std::string& db) {
  try {
    return server::open_timeline(db);
  } catch (const server::TimelineError& e) {
    throw std::runtime_error(std::string("--db: ") + e.what());
  }
}

void run_serve(ServeArgs a) {
  // Every thread started from here on inherits the mask, so SIGINT/SIGTERM reach only the
  // sigwait below and the shutdown runs in order instead of killing the process mid-write.
  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  std::signal(SIGPIPE, SIG_IGN);  // a client gone mid-answer is an error return, not an exit

  raise_file_limit();
  server::map_large_blocks();
  if (!a.token_file.empty()) a.api.token = read_token(a.token_file);  // before the slow load
  const std::unique_ptr<server::Timeline> timeline = open_db(a.db);
  // Replicas on one database share their sessions too: each runs some, any lists and stops
  // them all, and one takes over those of a replica that died.
  if (timeline->shared()) a.api.sessions.shared_db = a.db;
  const CapturedRoom loaded = load_captured_room(a.ilf, a.scene);
  const std::shared_ptr<const ilf::Ilf>& captured = loaded.ilf;
  const Scene& room = loaded.room;
  if (!a.objects.empty()) a.api.frames.objects = a.objects;
  a.api.scene_document = read_json_file(loaded.scene_path);
  std::tie(a.api.http.host, a.api.http.port) = parse_bind(a.bind);

  server::TemporalIlf temporal(room, captured, ilf::capture_light_state(*captured, room), *timeline,
                               a.temporal);
  const auto& pre = temporal.precompute_report();
  spdlog::info("DCP: {} UPoints precomputed in {:.2f} s; timeline {}: {} events", pre.upoints,
               pre.seconds, timeline->name(), temporal.stats().events);
  server::ApiService api(temporal, a.api);
  spdlog::info(
      "frames: {} ({} cameras, default '{}'), at most {} pixels and {} spp, {} renders "
      "at once and {} waiting, {} versions cached",
      a.objects.empty() ? std::string("the room without objects") : a.objects,
      api.frames().cameras().size(), api.frames().default_camera(), a.api.frames.max_pixels,
      a.api.frames.max_spp, a.api.frames.max_renders, a.api.frames.render_queue,
      a.api.frames.cache);
  // One line on stdout that scripts and tests read for the address.
  std::printf("tilf serving %s/v1 (timeline %s, %lld events%s)\n", api.url().c_str(),
              timeline->name().c_str(), static_cast<long long>(temporal.stats().events),
              a.api.token ? ", token required" : "");
  std::fflush(stdout);

  int sig = 0;
  sigwait(&signals, &sig);
  spdlog::info("{}: stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
  api.stop();
  spdlog::info("stopped; {} events on the timeline", temporal.stats().events);
}

}  // namespace

void add_serve_command(CLI::App& app) {
  auto a = std::make_shared<ServeArgs>();
  a->api.http.threads = 8;
  auto* cmd = app.add_subcommand(
      "serve", "Serve the temporal ILF over HTTP (docs/api.md) until SIGINT/SIGTERM");
  cmd->add_option("--ilf", a->ilf, "Captured .tilf")->required()->check(CLI::ExistingFile);
  cmd->add_option("--scene", a->scene, "Room scene JSON (default: the one the ILF records)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--objects", a->objects,
                  "Objects JSON that /v1/frames renders (default: the room without objects)")
      ->check(CLI::ExistingFile);
  cmd->add_option("--db", a->db,
                  "Timeline: a SQLite file (created if missing), or a PostgreSQL URL "
                  "(postgresql://user@host/db) that replicas share")
      ->capture_default_str();
  cmd->add_option("--bind", a->bind, "host:port to listen on (port 0: any free one)")
      ->capture_default_str();
  cmd->add_option("--token-file", a->token_file,
                  "File holding the bearer token that POST and DELETE calls must present")
      ->check(CLI::ExistingFile);
  cmd->add_flag("--protect-reads", a->api.protect_reads,
                "The token also covers frames and slices (the expensive reads)");
  cmd->add_option("--allow-host", a->api.allowed_hosts,
                  "A Host name (or name:port) to answer for besides loopback and the bound "
                  "address (repeatable)");
  cmd->add_option("--allow-origin", a->api.allowed_origins,
                  "A web origin (https://name[:port]) whose pages may call the API (repeatable)");
  cmd->add_flag("--allow-remote-without-token", a->api.allow_remote_without_token,
                "Serve a non-loopback address without --token-file");
  cmd->add_option_function<int>(
         "--idempotency-window",
         [a](int s) { a->api.idempotency_window = std::chrono::seconds(s); },
         "Seconds an answer is kept for a retry with the same Idempotency-Key [600]")
      ->check(CLI::Range(1, 86400));
  cmd->add_option("--max-header-bytes", a->api.http.max_header_bytes,
                  "Largest request line and headers (bytes); more get 431")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1024}, std::size_t{1} << 20));
  cmd->add_option("--max-headers", a->api.http.max_headers, "Most header lines; more get 431")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{8}, std::size_t{10000}));
  cmd->add_option_function<double>(
         "--request-timeout",
         [a](double s) {
           a->api.http.request_timeout = std::chrono::milliseconds(std::llround(s * 1000.0));
         },
         "Seconds to receive one request whole (head and body); slower get 408 [10]")
      ->check(CLI::Range(0.1, 3600.0));
  cmd->add_option("--max-connections", a->api.http.max_connections,
                  "Connections open at once; more get 503")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20));
  cmd->add_option("--max-connections-per-client", a->api.http.max_connections_per_client,
                  "Connections open at once from one client address; more get 503")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 20));
  cmd->add_option("--threads", a->api.http.threads, "HTTP request threads (streams have their own)")
      ->capture_default_str()
      ->check(CLI::Range(1, 256));
  cmd->add_option("--max-body", a->api.http.max_body_bytes, "Largest request body (bytes)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{256}, std::size_t{64} << 20));
  cmd->add_option("--max-sessions", a->api.sessions.max_running,
                  "Tracking sessions running at once")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{0}, std::size_t{64}));
  cmd->add_option_function<std::string>(
         "--media-root",
         [a](const std::string& dir) { a->api.sessions.media_root = std::filesystem::path(dir); },
         "Directory whose files sessions may replay (replay://); without it replay is refused")
      ->check(CLI::ExistingDirectory);
  cmd->add_option("--max-streams", a->api.max_streams, "Open timeline streams (SSE) at once")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{4096}));
  cmd->add_option("--max-slice-pixels", a->api.max_slice_pixels,
                  "Largest lat-long slice (width x height)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 26));
  cmd->add_option("--max-frame-pixels", a->api.frames.max_pixels, "Largest frame (width x height)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{1} << 26));
  cmd->add_option("--max-spp", a->api.frames.max_spp, "Most samples per pixel of a frame")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  cmd->add_option("--max-renders", a->api.frames.max_renders, "Frames rendering at once")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{64}));
  cmd->add_option("--render-queue", a->api.frames.render_queue,
                  "Frames waiting for a render slot; more get 503")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{0}, std::size_t{256}));
  cmd->add_option("--frame-cache", a->api.frames.cache,
                  "Materialised snapshot versions kept for frames and slices")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{64}));
  cmd->add_option("--upoints", a->temporal.dcp.upoints, "DCP UPoints over the room")
      ->capture_default_str()
      ->check(CLI::Range(16, 16384));
  cmd->add_option("--max-clock-skew", a->temporal.max_future_skew,
                  "How far (seconds) past the server clock a change's t may be")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 86400.0));
  cmd->add_option("--max-lights", a->temporal.max_lights,
                  "Lights present at once, beyond which POST /v1/lights is refused (429)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{1}, std::size_t{4096}));
  cmd->add_option("--max-added-lights", a->temporal.max_added_lights,
                  "Lights POST /v1/lights may add while the service runs (each keeps a DCP "
                  "response in memory, also once removed)")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{0}, std::size_t{65536}));
  cmd->add_option("--snapshot-cache", a->temporal.snapshot_cache,
                  "Snapshot versions cached besides the latest")
      ->capture_default_str()
      ->check(CLI::Range(std::size_t{0}, std::size_t{4096}));
  cmd->callback([a] { run_serve(*a); });
}

}  // namespace tilf::cli
