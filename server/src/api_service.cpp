// The API's transport side: route registration with one wrapper (auth, errors, metrics),
// the JSON error handler for requests no route takes, and the session → timeline sink.
#include <spdlog/spdlog.h>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>

#include <algorithm>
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
  send_json(res, error_json(code, message, field), status);
}

// A client can send any token as its method: unknown ones share one series.
std::string_view Metrics::method_label(std::string_view method) {
  for (const std::string_view known : {"GET", "HEAD", "POST", "PUT", "PATCH", "DELETE", "OPTIONS"})
    if (method == known) return known;
  return "other";
}

void Metrics::observe(std::string_view method, const std::string& route, int status,
                      double seconds) {
  const std::lock_guard lock(mutex_);
  const std::string m(method_label(method));
  ++requests_[{m, route, status}];
  if (seconds < 0.0) return;
  Histogram& h = latency_[{m, route}];
  for (std::size_t i = 0; i < kBuckets.size(); ++i) {
    if (seconds <= kBuckets[i]) {
      ++h.buckets[i];
      break;
    }
  }
  h.sum += seconds;
  ++h.count;
}

void Metrics::write(PrometheusText& out) const {
  const std::lock_guard lock(mutex_);
  out.family("tilf_http_requests_total", "counter", "HTTP requests by method, route and status.");
  for (const auto& [key, n] : requests_) {
    const auto& [method, route, status] = key;
    out.sample("tilf_http_requests_total",
               {{"method", method}, {"route", route}, {"status", std::to_string(status)}}, n);
  }
  out.family("tilf_http_request_duration_seconds", "histogram",
             "Handler time by method and route.");
  for (const auto& [key, h] : latency_) {
    out.histogram("tilf_http_request_duration_seconds",
                  {{"method", key.first}, {"route", key.second}}, kBuckets, h.buckets, h.sum,
                  h.count);
  }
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

void install(httplib::Server& server, ApiService::Context& ctx,
             const std::shared_ptr<const std::vector<Route>>& table) {
  for (const Route& r : *table) {
    const Route* route = &r;  // the table outlives the server's handlers
    auto wrapped = [&ctx, route](const httplib::Request& req, httplib::Response& res) {
      const auto t0 = std::chrono::steady_clock::now();
      try {
        if (req.method == "HEAD" && route->access == Access::Read) {
          // The headers of an image answer, without rendering it.
          res.status = 200;
          res.set_header("Content-Type",
                         req.get_param_value("format") == "exr" ? "image/x-exr" : "image/png");
        } else {
          route->handler(req, res, ctx);  // token, Host and Origin: checked by the admission
        }
      } catch (const HttpError& e) {
        if (e.status() == 401) res.set_header("WWW-Authenticate", "Bearer");
        send_error(res, e.status(), e.code(), e.what(), e.field());
      } catch (const TimelineError& e) {
        // A read of a store that is away (a shared database restarting): worth a retry.
        res.set_header("Retry-After", "1");
        send_error(res, 503, "unavailable", e.what());
      } catch (const std::exception& e) {
        spdlog::error("{} {}: {}", req.method, req.path, e.what());
        send_error(res, 500, "internal", e.what());
      }
      if (res.status < 0) res.status = 200;
      ctx.metrics.observe(
          req.method, route->path, res.status,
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

bool path_matches(std::string_view pattern, std::string_view path) {
  // Plain string work: GCC 12 warns falsely inside <regex> in sanitizer builds.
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

ApiService::ApiService(TemporalIlf& temporal, const ApiOptions& options)
    : ctx_(std::make_unique<Context>(temporal, options)) {
  Context& ctx = *ctx_;
  // A session's change keeps its capture time unless another source already put the
  // timeline past it (two sessions at once): then it lands at the timeline's end. A replay
  // faster than real time (pace=asap) runs ahead of the clock: its changes land at most now.
  ChangeSink sink = [&ctx](const LightState& state, std::int64_t t_ns, const std::string& id) {
    Change change{state, std::min(t_ns, wall_clock_ns()), nullptr};
    try {
      ctx.temporal.post(change, "session/" + id);
    } catch (const ChangeError& e) {
      if (e.code() != ChangeErrorCode::Conflict) throw;
      change.t_ns.reset();
      ctx.temporal.post(change, "session/" + id);
      ++ctx.session_retimed;
    }
    ++ctx.session_changes;
  };
  PriorSource prior = [&ctx]() -> std::optional<LightState> {
    // Only the captured lights: one added over the API is no light of the room's, and no
    // tracker follows it.
    LightState now = ctx.temporal.lights();
    const LightState captured = ctx.temporal.lights_at_capture();
    std::erase_if(now.lights, [&captured](const LightChange& c) {
      return std::none_of(captured.lights.begin(), captured.lights.end(),
                          [&c](const LightChange& k) { return k.id == c.id; });
    });
    try {
      return validate_light_state(now, ctx.temporal.room());
    } catch (const SceneError&) {
      return std::nullopt;  // the room declares other ids than the ILF: no prior
    }
  };
  ctx.sessions = std::make_unique<Sessions>(std::move(sink), options.sessions, std::move(prior));
  ctx.frames = std::make_unique<FrameRenderer>(temporal, options.frames);

  if (!options.token && !options.allow_remote_without_token &&
      !is_loopback_host(options.http.host)) {
    throw std::invalid_argument("refusing to serve " + options.http.host +
                                " without a token: give --token-file, or "
                                "--allow-remote-without-token to serve it open");
  }
  auto table = std::make_shared<const std::vector<Route>>(api_routes());
  HttpOptions http = options.http;
  http.stream_threads = static_cast<int>(options.max_streams);
  Admission admission;
  admission.admit = [table, rules = access_rules(options)](const RequestHead& head,
                                                           const Endpoint& local) {
    return admit_request(head, local, rules, *table);
  };
  admission.is_stream = [table](const RequestHead& head) {
    return std::any_of(table->begin(), table->end(), [&](const Route& r) {
      return r.stream && r.method == head.method && path_matches(r.path, head.path());
    });
  };
  http_ = std::make_unique<HttpService>(
      http, [&ctx, table](httplib::Server& server) { install(server, ctx, table); },
      std::move(admission));
  ctx.http = http_.get();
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

TransportStats ApiService::transport() const {
  return http_->stats();
}

std::string ApiService::handle_raw(std::string_view request) {
  return http_->handle_raw(request);
}

std::vector<RouteInfo> ApiService::routes() const {
  std::vector<RouteInfo> out;
  for (const Route& r : api_routes())
    out.push_back({r.method, r.path});
  return out;
}

}  // namespace tilf::server
