// The API's transport side: route registration with one wrapper (auth, errors, metrics),
// the JSON error handler for requests no route takes, and the session → timeline sink.
#include <spdlog/spdlog.h>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>

#include <cmath>
#include <sstream>

#include "api_internal.hpp"

namespace tilf::server {

void send_json(httplib::Response& res, const nlohmann::json& body, int status) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void send_error(httplib::Response& res, int status, const std::string& code,
                const std::string& message, const std::string& field) {
  send_json(res,
            {{"error",
              {{"code", code},
               {"message", message},
               {"field", field.empty() ? nlohmann::json(nullptr) : nlohmann::json(field)}}}},
            status);
}

void Metrics::observe(const std::string& method, const std::string& route, int status,
                      double seconds) {
  const std::lock_guard lock(mutex_);
  ++requests_[{method, route, status}];
  if (seconds < 0.0) return;
  Histogram& h = latency_[{method, route}];
  for (std::size_t i = 0; i < kBuckets.size(); ++i) {
    if (seconds <= kBuckets[i]) {
      ++h.buckets[i];
      break;
    }
  }
  h.sum += seconds;
  ++h.count;
}

std::string Metrics::prometheus() const {
  const std::lock_guard lock(mutex_);
  std::ostringstream out;
  out << "# HELP tilf_http_requests_total HTTP requests by method, route and status.\n"
         "# TYPE tilf_http_requests_total counter\n";
  for (const auto& [key, n] : requests_) {
    const auto& [method, route, status] = key;
    out << "tilf_http_requests_total{method=\"" << method << "\",route=\"" << route
        << "\",status=\"" << status << "\"} " << n << "\n";
  }
  out << "# HELP tilf_http_request_duration_seconds Handler time by method and route.\n"
         "# TYPE tilf_http_request_duration_seconds histogram\n";
  for (const auto& [key, h] : latency_) {
    const std::string labels = "method=\"" + key.first + "\",route=\"" + key.second + "\"";
    std::uint64_t cumulative = 0;
    for (std::size_t i = 0; i < kBuckets.size(); ++i) {
      cumulative += h.buckets[i];
      out << "tilf_http_request_duration_seconds_bucket{" << labels << ",le=\"" << kBuckets[i]
          << "\"} " << cumulative << "\n";
    }
    out << "tilf_http_request_duration_seconds_bucket{" << labels << ",le=\"+Inf\"} " << h.count
        << "\n"
        << "tilf_http_request_duration_seconds_sum{" << labels << "} " << h.sum << "\n"
        << "tilf_http_request_duration_seconds_count{" << labels << "} " << h.count << "\n";
  }
  return out.str();
}

namespace {

// "/v1/sessions/{id}" → "/v1/sessions/([^/]+)"; other regex characters are escaped.
std::string route_regex(const std::string& path) {
  std::string out;
  for (std::size_t i = 0; i < path.size(); ++i) {
    const char c = path[i];
    if (c == '{') {
      i = path.find('}', i);
      out += "([^/]+)";
    } else if (std::string_view(".+*?()[]^$|\\").find(c) != std::string_view::npos) {
      out += '\\';
      out += c;
    } else {
      out += c;
    }
  }
  return out;
}

// Whether path fits an OpenAPI path ("{name}": one non-empty segment). Plain string work:
// GCC 12 warns falsely inside <regex> in sanitizer builds.
bool path_matches(std::string_view pattern, std::string_view path) {
  while (!pattern.empty() && !path.empty()) {
    if (pattern.front() == '{') {
      const auto close = pattern.find('}');
      const auto slash = path.find('/');
      if (close == std::string_view::npos || slash == 0) return false;
      pattern.remove_prefix(close + 1);
      path.remove_prefix(slash == std::string_view::npos ? path.size() : slash);
    } else {
      if (pattern.front() != path.front()) return false;
      pattern.remove_prefix(1);
      path.remove_prefix(1);
    }
  }
  return pattern.empty() && path.empty();
}

// Constant time in the token's length, so that timing does not reveal a matching prefix.
bool same_token(const std::string& given, const std::string& token) {
  unsigned diff = given.size() == token.size() ? 0u : 1u;
  for (std::size_t i = 0; i < token.size(); ++i)
    diff |= static_cast<unsigned>(token[i] ^ (i < given.size() ? given[i] : 0));
  return diff == 0;
}

void check_token(const httplib::Request& req, const std::string& token) {
  const std::string header = req.get_header_value("Authorization");
  static const std::string kBearer = "Bearer ";
  if (header.empty())
    throw HttpError(401, "unauthorized", "Authorization", "this call needs a bearer token");
  if (header.compare(0, kBearer.size(), kBearer) != 0 ||
      !same_token(header.substr(kBearer.size()), token)) {
    throw HttpError(401, "unauthorized", "Authorization", "the bearer token is not valid");
  }
}

void install(httplib::Server& server, ApiService::Context& ctx,
             const std::shared_ptr<const std::vector<Route>>& table) {
  for (const Route& r : *table) {
    const Route* route = &r;  // the table outlives the server's handlers
    auto wrapped = [&ctx, route](const httplib::Request& req, httplib::Response& res) {
      const auto t0 = std::chrono::steady_clock::now();
      try {
        if (route->mutating && ctx.options.token) check_token(req, *ctx.options.token);
        route->handler(req, res, ctx);
      } catch (const HttpError& e) {
        if (e.status() == 401) res.set_header("WWW-Authenticate", "Bearer");
        send_error(res, e.status(), e.code(), e.what(), e.field());
      } catch (const std::exception& e) {
        spdlog::error("{} {}: {}", req.method, req.path, e.what());
        send_error(res, 500, "internal", e.what());
      }
      if (res.status < 0) res.status = 200;
      ctx.metrics.observe(
          route->method, route->path, res.status,
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    };
    const std::string pattern = route_regex(route->path);
    if (route->method == "GET") {
      server.Get(pattern, wrapped);
    } else if (route->method == "POST") {
      server.Post(pattern, wrapped);
    } else if (route->method == "DELETE") {
      server.Delete(pattern, wrapped);
    } else {
      throw std::logic_error("route " + route->path + ": unsupported method " + route->method);
    }
  }
  // Requests no handler answered (unknown path or method, body too large, unparsable
  // request): the same error shape, counted under the route the path matches if any.
  server.set_error_handler(httplib::Server::HandlerWithResponse(
      [&ctx, table](const httplib::Request& req, httplib::Response& res) {
        if (!res.body.empty()) return httplib::Server::HandlerResponse::Unhandled;  // ours
        std::string route = "unmatched", allow;
        for (const Route& r : *table) {
          if (!path_matches(r.path, req.path)) continue;
          route = r.path;
          allow += (allow.empty() ? "" : ", ") + r.method;
        }
        if (res.status == 404 && !allow.empty()) {
          res.set_header("Allow", allow);
          send_error(res, 405, "method_not_allowed",
                     req.method + " " + req.path + " is not supported (allowed: " + allow + ")");
        } else if (res.status == 404) {
          send_error(res, 404, "not_found", "no route for " + req.method + " " + req.path);
        } else if (res.status == 413) {
          send_error(res, 413, "payload_too_large",
                     "the request body is larger than " +
                         std::to_string(ctx.options.http.max_body_bytes) + " bytes");
        } else {
          send_error(
              res, res.status, res.status < 500 ? "bad_request" : "http_error",
              "the request could not be processed (HTTP " + std::to_string(res.status) + ")");
        }
        ctx.metrics.observe(req.method, route, res.status, -1.0);
        return httplib::Server::HandlerResponse::Handled;
      }));
  server.set_exception_handler(
      [](const httplib::Request&, httplib::Response& res, std::exception_ptr) {
        send_error(res, 500, "internal", "unexpected error");
      });
}

}  // namespace

ApiService::ApiService(TemporalIlf& temporal, const ApiOptions& options)
    : ctx_(std::make_unique<Context>(temporal, options)) {
  Context& ctx = *ctx_;
  // A session's change keeps its capture time unless another source already put the
  // timeline past it (two sessions at once): then it lands at the timeline's end. A replay
  // faster than real time (pace=asap) runs ahead of the clock: its changes land at most now.
  ChangeSink sink = [&ctx](const nlohmann::json& state, std::int64_t t_ns, const std::string& id) {
    nlohmann::json body = state;
    const std::int64_t now = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
    body["t"] = static_cast<double>(std::min(t_ns, now)) * 1e-9;
    try {
      ctx.temporal.post(body, "session/" + id);
    } catch (const ChangeError& e) {
      if (e.code() != "conflict") throw;
      body.erase("t");
      ctx.temporal.post(body, "session/" + id);
      ++ctx.session_retimed;
    }
    ++ctx.session_changes;
  };
  PriorSource prior = [&ctx]() -> std::optional<LightState> {
    try {
      return parse_light_state(ctx.temporal.lights(), ctx.temporal.room());
    } catch (const SceneError&) {
      return std::nullopt;  // the room declares other ids than the ILF: no prior
    }
  };
  ctx.sessions = std::make_unique<Sessions>(std::move(sink), options.sessions, std::move(prior));
  ctx.frames = std::make_unique<FrameRenderer>(temporal, options.frames);

  auto table = std::make_shared<const std::vector<Route>>(api_routes());
  HttpOptions http = options.http;
  http.threads = options.http.threads + static_cast<int>(options.max_streams);
  http_ = std::make_unique<HttpService>(
      http, [&ctx, table](httplib::Server& server) { install(server, ctx, table); });
}

ApiService::~ApiService() {
  stop();
}

void ApiService::stop() {
  ctx_->stopping = true;  // streams end at their next wake-up (well under a second)
  ctx_->sessions->stop_all();
  ctx_->frames->stop();  // waiting frames get 503; those rendering finish
  http_->stop();
}

int ApiService::port() const {
  return http_->port();
}
const std::string& ApiService::host() const {
  return http_->host();
}
std::string ApiService::url() const {
  const bool v6 = host().find(':') != std::string::npos;
  return "http://" + (v6 ? "[" + host() + "]" : host()) + ":" + std::to_string(port());
}

Sessions& ApiService::sessions() {
  return *ctx_->sessions;
}

FrameRenderer& ApiService::frames() {
  return *ctx_->frames;
}

std::vector<RouteInfo> ApiService::routes() const {
  std::vector<RouteInfo> out;
  for (const Route& r : api_routes())
    out.push_back({r.method, r.path});
  return out;
}

}  // namespace tilf::server
