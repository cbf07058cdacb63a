#include <tilf/server/http_service.hpp>

#include <httplib.h>
#include <sys/socket.h>

#include <chrono>
#include <stdexcept>
#include <thread>

#include "connection_gate.hpp"
#include "version.hpp"  // generated

namespace tilf::server {

// httplib's server with its per-connection work handed to the gate: the accepting thread
// adopts each socket into the gate instead of giving it a pool thread.
class GatedServer final : public httplib::Server {
 public:
  void set_gate(ConnectionGate* gate) { gate_ = gate; }

  // httplib listens with a backlog of 5: a burst of clients would wait for the kernel's
  // SYN retries (seconds). listen() again on the bound socket only raises the backlog.
  void widen_backlog() { ::listen(svr_sock_, SOMAXCONN); }

  // One buffered request on strm (the gate's serve callback).
  bool answer(httplib::Stream& strm, bool close_connection) {
    bool connection_closed = false;
    const bool ok = process_request(strm, close_connection, connection_closed, nullptr);
    return ok && !connection_closed;
  }

 private:
  bool process_and_close_socket(socket_t sock) override {
    gate_->adopt(sock);
    return true;
  }

  ConnectionGate* gate_ = nullptr;
};

// The accepting thread runs each task (an adoption, which does not block) at once.
class InlineQueue final : public httplib::TaskQueue {
 public:
  void enqueue(std::function<void()> fn) override { fn(); }
  void shutdown() override {}
};

namespace {

void send_json(httplib::Response& res, const nlohmann::json& body, int status = 200) {
  res.status = status;
  res.set_content(body.dump(), "application/json");
}

void add_health_routes(httplib::Server& server) {
  server.Get("/v1/health", [](const httplib::Request&, httplib::Response& res) {
    send_json(res, {{"status", "ok"}, {"version", kTilfVersion}});
  });
  server.set_error_handler([](const httplib::Request& req, httplib::Response& res) {
    if (!res.body.empty()) return;
    send_json(res,
              error_json(res.status == 404 ? "not_found" : "http_error",
                         "no route for " + req.method + " " + req.path),
              res.status);
  });
}

GateOptions gate_options(const HttpOptions& o) {
  GateOptions g;
  g.framing = {o.max_header_bytes, o.max_headers, o.max_body_bytes};
  g.request_timeout = o.request_timeout;
  g.keep_alive = o.keep_alive;
  g.keep_alive_requests = static_cast<std::size_t>(std::max(1, o.keep_alive_requests));
  g.max_connections = o.max_connections;
  g.max_connections_per_client = o.max_connections_per_client;
  g.request_threads = static_cast<std::size_t>(std::max(1, o.threads));
  g.stream_threads = static_cast<std::size_t>(std::max(1, o.stream_threads));
  return g;
}

}  // namespace

nlohmann::json error_json(const std::string& code, const std::string& message,
                          const std::string& field) {
  return {{"error",
           {{"code", code},
            {"message", message},
            {"field", field.empty() ? nlohmann::json(nullptr) : nlohmann::json(field)}}}};
}

struct HttpService::State {
  HttpOptions options;
  GatedServer server;
  std::unique_ptr<ConnectionGate> gate;
  int port = 0;
  std::thread thread;
};

HttpService::HttpService(const HttpOptions& options, const Routes& routes, Admission admission)
    : state_(std::make_unique<State>()) {
  State& s = *state_;
  s.options = options;
  GateCallbacks callbacks;
  callbacks.admit = std::move(admission.admit);
  callbacks.is_stream = std::move(admission.is_stream);
  callbacks.serve = [&server = s.server](httplib::Stream& strm, bool close) {
    return server.answer(strm, close);
  };
  callbacks.error_body = [](const Refusal& r) {
    return error_json(r.code, r.message, r.field).dump();
  };
  s.gate = std::make_unique<ConnectionGate>(gate_options(options), std::move(callbacks));
  s.server.set_gate(s.gate.get());
  // httplib takes ownership of the queue it gets from this factory.
  s.server.new_task_queue = [] { return new InlineQueue(); };
  s.server.set_payload_max_length(options.max_body_bytes);
  s.server.set_tcp_nodelay(true);  // small JSON answers must not wait for Nagle
  if (routes) {
    routes(s.server);
  } else {
    add_health_routes(s.server);
  }
  if (options.port == 0) {
    s.port = s.server.bind_to_any_port(options.host);
  } else {
    s.port = s.server.bind_to_port(options.host, options.port) ? options.port : -1;
  }
  if (s.port <= 0) {
    throw std::runtime_error("HTTP: cannot bind " + options.host + ":" +
                             std::to_string(options.port));
  }
  s.server.widen_backlog();
  s.thread = std::thread([&s] { s.server.listen_after_bind(); });
  // 0.11 has no wait_until_ready(); the socket is already bound, so this is short.
  while (!s.server.is_running())
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
}

HttpService::~HttpService() {
  stop();
}

void HttpService::stop() {
  if (!state_->thread.joinable()) return;
  state_->server.stop();  // no more accepts
  state_->thread.join();
  state_->gate->stop();  // waiting connections closed, handlers finished
}

int HttpService::port() const {
  return state_->port;
}
const std::string& HttpService::host() const {
  return state_->options.host;
}

bool HttpService::client_connected(const httplib::Request& req) const {
  return state_->gate->client_connected(req.remote_addr, req.remote_port);
}

TransportStats HttpService::stats() const {
  const GateStats g = state_->gate->stats();
  return {g.accepted, g.requests, g.refused, g.open, g.streams};
}

std::string HttpService::handle_raw(std::string_view request) {
  int pair[2] = {-1, -1};
  if (::socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0, pair) != 0)
    throw std::runtime_error("handle_raw: socketpair failed");
  const UniqueFd client(pair[1]);
  state_->gate->adopt(pair[0]);
  // Written from a second thread, so that a long answer to an early request cannot block
  // the writing of a later one.
  std::thread writer([&client, request] {
    std::size_t sent = 0;
    while (sent < request.size()) {
      const ssize_t n =
          ::send(client.get(), request.data() + sent, request.size() - sent, MSG_NOSIGNAL);
      if (n <= 0) break;
      sent += static_cast<std::size_t>(n);
    }
    ::shutdown(client.get(), SHUT_WR);
  });
  std::string answer;
  char buf[16384];
  for (;;) {
    const ssize_t n = ::recv(client.get(), buf, sizeof buf, 0);
    if (n <= 0) break;
    answer.append(buf, static_cast<std::size_t>(n));
  }
  writer.join();
  return answer;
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
