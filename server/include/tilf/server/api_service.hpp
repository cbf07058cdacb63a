#pragma once
// The service's HTTP API under /v1 (DESIGN.md §7, docs/api.md) over a TemporalIlf: health and
// Prometheus metrics, scene and lights, light changes, the timeline (range and SSE stream),
// frames and ILF slices at time t, and live tracking sessions, described by /v1/openapi.json.
//
// Every error is {"error": {"code", "message", "field"}} with a 4xx/5xx status. Mutating calls
// (POST, DELETE) need "Authorization: Bearer <token>" when a token is configured, and frames
// and slices too with protect_reads; Host and Origin are checked on every request
// (api_access.cpp, docs/api.md "Security").
#include <tilf/server/frame_renderer.hpp>
#include <tilf/server/http_service.hpp>
#include <tilf/server/sessions.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <chrono>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace tilf::server {

struct ApiOptions {
  // host, port, request threads (SSE streams get max_streams of their own), the transport's
  // limits.
  HttpOptions http;
  std::optional<std::string> token;  // bearer token for POST/DELETE; unset: open
  bool protect_reads = false;        // the token also covers frames and slices
  // Host names (or "name:port") this service answers for besides loopback and its address.
  std::vector<std::string> allowed_hosts;
  std::vector<std::string> allowed_origins;      // web origins ("https://viewer.example") allowed
  bool allow_remote_without_token = false;       // bind a non-loopback address with no token
  std::chrono::seconds idempotency_window{600};  // answers kept for Idempotency-Key retries
  std::size_t max_streams = 128;                 // concurrent SSE clients; more get 503
  std::size_t max_slice_pixels = 1024 * 512;     // width × height of a lat-long slice
  std::size_t max_timeline_page = 10000;         // events per GET /v1/timeline
  std::chrono::milliseconds heartbeat{15000};    // SSE comment line on an idle stream
  SessionsOptions sessions;                      // concurrent tracking sessions
  FrameOptions frames;  // GET /v1/frames: objects, size and spp limits, render pool, cache
  nlohmann::json scene_document;  // the room's scene file, echoed by GET /v1/scene (optional)
};

struct RouteInfo {
  std::string method;  // "GET", "POST", "DELETE"
  std::string path;    // OpenAPI form: "/v1/lights/{id}"
  bool operator==(const RouteInfo&) const = default;
};

class ApiService {
 public:
  // temporal must outlive the service. Loads options.frames.objects (SceneError), then binds
  // and serves before returning.
  ApiService(TemporalIlf& temporal, const ApiOptions& options);
  ~ApiService();  // stop()
  ApiService(const ApiService&) = delete;
  ApiService& operator=(const ApiService&) = delete;

  int port() const;
  const std::string& host() const;
  std::string url() const;  // "http://host:port"
  // Ends open streams, stops the sessions (their changes so far stay on the timeline), stops
  // listening and joins every handler. Idempotent.
  void stop();

  Sessions& sessions();
  FrameRenderer& frames();
  // Every route the server answers, in registration order: what /v1/openapi.json documents.
  std::vector<RouteInfo> routes() const;
  // The transport's counters (connections, refusals before routing).
  TransportStats transport() const;
  // Raw request bytes answered through the whole service in-process (HttpService::handle_raw).
  std::string handle_raw(std::string_view request);

  struct Context;  // shared with the route handlers (api_routes.cpp)

 private:
  std::unique_ptr<Context> ctx_;
  std::unique_ptr<HttpService> http_;
};

// The OpenAPI 3 document served at /v1/openapi.json.
const nlohmann::json& openapi_document();

}  // namespace tilf::server
