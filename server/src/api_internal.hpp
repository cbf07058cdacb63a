#pragma once
// What api_service.cpp (transport, auth, metrics, errors) and api_routes.cpp (the handlers)
// share. httplib stays inside these few translation units.
#include <httplib.h>
#include <tilf/ilf/ilf.hpp>
#include <tilf/server/api_service.hpp>
#include <tilf/server/http_service.hpp>
#include <tilf/server/request_head.hpp>

#include <array>
#include <atomic>
#include <deque>
#include <map>
#include <mutex>
#include <stdexcept>
#include <string>
#include <tuple>

#include "idempotency.hpp"
#include "prometheus.hpp"

namespace tilf::server {

// A refused request: the route wrapper turns it into the one error shape.
class HttpError : public std::runtime_error {
 public:
  HttpError(int status, std::string code, std::string field, const std::string& message)
      : std::runtime_error(message),
        status_(status),
        code_(std::move(code)),
        field_(std::move(field)) {}
  int status() const { return status_; }
  const std::string& code() const { return code_; }
  const std::string& field() const { return field_; }

 private:
  int status_;
  std::string code_, field_;
};

void send_json(httplib::Response& res, const nlohmann::json& body, int status = 200);
// {"error": {"code", "message", "field"}}; an empty field is sent as null.
void send_error(httplib::Response& res, int status, const std::string& code,
                const std::string& message, const std::string& field = "");

// Request counts by (method, route, status) and handler latency by (method, route), for the
// Prometheus text format.
class Metrics {
 public:
  static constexpr std::array<double, 12> kBuckets = {0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025,
                                                      0.05,   0.1,   0.25,   0.5,   1.0,  2.5};
  // seconds < 0: not timed (requests answered before routing). Methods other than the
  // standard ones are counted as "other".
  void observe(std::string_view method, const std::string& route, int status, double seconds);
  void write(PrometheusText& out) const;
  static std::string_view method_label(std::string_view method);

 private:
  struct Histogram {
    std::array<std::uint64_t, kBuckets.size()> buckets{};  // cumulative on output only
    double sum = 0.0;
    std::uint64_t count = 0;
  };
  mutable std::mutex mutex_;
  std::map<std::tuple<std::string, std::string, int>, std::uint64_t> requests_;
  std::map<std::pair<std::string, std::string>, Histogram> latency_;
};

// The newest events as SSE "change" blocks, read from SQLite once for every stream: a fan-out
// to N clients costs one query per batch instead of N, each of which would queue behind the
// appends' fsync on the timeline's lock.
class RecentEvents {
 public:
  struct Block {
    std::int64_t id = 0;
    std::string text;  // "id: …\nevent: change\ndata: …\n\n"
  };
  explicit RecentEvents(std::size_t capacity = 4096) : capacity_(capacity) {}
  // Events with id > after_id, at most limit of them; last_hint: the timeline's last id as the
  // caller knows it (the cache reads SQLite only when it is behind that).
  std::vector<Block> after(const Timeline& timeline, std::int64_t after_id, std::size_t limit,
                           std::int64_t last_hint);

 private:
  std::mutex mutex_;
  std::deque<Block> blocks_;  // consecutive ids
  std::size_t capacity_;
};

struct ApiService::Context {
  Context(TemporalIlf& t, const ApiOptions& o)
      : temporal(t), options(o), started(std::chrono::steady_clock::now()) {}

  TemporalIlf& temporal;
  const ApiOptions options;
  Metrics metrics;
  std::unique_ptr<Sessions> sessions;
  std::atomic<bool> stopping{false};
  std::atomic<std::size_t> streams{0};  // open SSE responses
  std::atomic<std::uint64_t> session_changes{0}, session_retimed{0};
  RecentEvents recent;
  IdempotencyCache idempotency{options.idempotency_window, 65536};
  const std::chrono::steady_clock::time_point started;

  // Frames, and the materialised snapshot tables that frames and slices read.
  std::unique_ptr<FrameRenderer> frames;
  const HttpService* http = nullptr;  // set once serving: client_connected(), stats()
};

// Who may call a route: anyone; anyone unless --protect-reads (expensive reads: frames,
// slices); only token holders (mutating calls).
enum class Access { Open, Read, Write };

using RouteHandler =
    std::function<void(const httplib::Request&, httplib::Response&, ApiService::Context&)>;

struct Route {
  std::string method;  // "GET", "POST", "DELETE"
  std::string path;    // OpenAPI form; "{name}" matches one path segment
  Access access = Access::Open;
  bool stream = false;  // a long-lived answer (runs on the stream threads)
  RouteHandler handler;
};

// Whether path fits an OpenAPI path ("{name}": one non-empty segment).
bool path_matches(std::string_view pattern, std::string_view path);

// The access rules of api_access.cpp, fixed at start.
struct AccessRules {
  std::optional<std::string> token;
  bool protect_reads = false;
  std::string bound_host;  // lower case, "[v6]"; empty for a wildcard address
  std::vector<std::string> allowed_hosts, allowed_origins;  // lower case
};
AccessRules access_rules(const ApiOptions& options);
bool is_loopback_host(std::string_view host);
// Token, Host, Origin and Content-Type of a request, from its head (nullopt: admitted).
std::optional<Refusal> admit_request(const RequestHead& head, const Endpoint& local,
                                     const AccessRules& rules, const std::vector<Route>& table);

// Every route of the API, in the order they are registered (api_routes.cpp).
std::vector<Route> api_routes();

}  // namespace tilf::server
