#include <tilf/server/http_service.hpp>

#include <httplib.h>

#include <chrono>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <thread>

#include "version.hpp"  // generated

namespace tilf::server {

struct HttpService::State {
  HttpOptions options;
  httplib::Server server;
  int port = 0;
  std::thread thread;
};

namespace {

void send_json(httplib::Response& res, const nlohmann::json& body, int status = 200) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void add_routes(httplib::Server& server) {
  server.Get("/v1/health", [](const httplib::Request&, httplib::Response& res) {
    send_json(res, {{"status", "ok"}, {"version", kTilfVersion}});
  });
  server.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    // Keep one error shape everywhere: {"error": {"code", "message", "field"}}.
    if (!res.body.empty()) return;
    send_json(res,
              {{"error",
                {{"code", res.status == 404 ? "not_found" : "http_error"},
                 {"message", "no route for " + req.method + " " + req.path},
                 {"field", nullptr}}}},
              res.status);
  });
}

}  // namespace

HttpService::HttpService(const HttpOptions& options, const Routes& routes)
    : state_(std::make_unique<State>()) {
  state_->options = options;
  const int threads = options.threads;
  // httplib takes ownership of the queue it gets from this factory.
  state_->server.new_task_queue = [threads] { return new httplib::ThreadPool(threads); };
  state_->server.set_keep_alive_timeout(options.keep_alive_seconds);
  state_->server.set_keep_alive_max_count(static_cast<std::size_t>(options.keep_alive_requests));
  state_->server.set_payload_max_length(options.max_body_bytes);
  state_->server.set_tcp_nodelay(true);  // small JSON answers must not wait for Nagle
  if (routes) {
    routes(state_->server);
  } else {
    add_routes(state_->server);
  }
  if (options.port == 0) {
    state_->port = state_->server.bind_to_any_port(options.host);
  } else {
    state_->port = state_->server.bind_to_port(options.host, options.port) ? options.port : -1;
  }
  if (state_->port <= 0) {
    throw std::runtime_error("HTTP: cannot bind " + options.host + ":" +
                             std::to_string(options.port));
  }
  state_->thread = std::thread([this] { state_->server.listen_after_bind(); });
  // 0.11 has no wait_until_ready(); the socket is already bound, so this is short.
  while (!state_->server.is_running())
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

HttpService::~HttpService() {
  stop();
}

void HttpService::stop() {
  if (!state_->thread.joinable()) return;
  state_->server.stop();
  state_->thread.join();
}

int HttpService::port() const {
  return state_->port;
}
const std::string& HttpService::host() const {
  return state_->options.host;
}

std::string httplib_version() {
  return CPPHTTPLIB_VERSION;
}

std::string json_version() {
  return std::to_string(NLOHMANN_JSON_VERSION_MAJOR) + "." +
         std::to_string(NLOHMANN_JSON_VERSION_MINOR) + "." +
         std::to_string(NLOHMANN_JSON_VERSION_PATCH);
}

}  // namespace tilf::server
