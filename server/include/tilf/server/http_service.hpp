#pragma once
// The HTTP transport of the service (cpp-httplib behind a connection gate). It owns its
// threads: constructed bound and serving, stopped and joined by the destructor. Routes come
// from the caller (ApiService); without them it answers /v1/health and gives JSON errors.
//
// Requests are read whole by the gate (connection_gate.hpp) within the limits below before a
// handler thread sees them; the admission rule judges each request's head before its body is
// read.
#include <tilf/server/request_head.hpp>

#include <chrono>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

namespace httplib {
class Server;
struct Request;
}  // namespace httplib

namespace tilf::server {

struct HttpOptions {
  std::string host = "127.0.0.1";              // loopback by default (DESIGN.md §7)
  int port = 0;                                // 0: an ephemeral port chosen by the kernel
  int threads = 4;                             // request handler threads
  int stream_threads = 16;                     // handler threads for long-lived answers (streams)
  std::chrono::milliseconds keep_alive{2000};  // an idle connection is closed after this
  int keep_alive_requests = 100;               // per connection, then the server closes it
  std::size_t max_body_bytes = 65536;          // Content-Length or chunked; larger get 413
  std::size_t max_header_bytes = 16384;        // request line and headers; larger get 431
  std::size_t max_headers = 100;               // header lines; more get 431
  std::chrono::milliseconds request_timeout{10000};  // to receive one request whole, else 408
  std::size_t max_connections = 512;                 // open at once; more get 503
  std::size_t max_connections_per_client = 64;       // per client address; more get 503
};

// What the service decides from a request's head, before the transport reads its body.
struct Admission {
  // Judges a request from its head (nullopt: admitted); runs before the body is read. local:
  // the address and port the client connected to.
  std::function<std::optional<Refusal>(const RequestHead&, const Endpoint& local)> admit;
  // Whether the request's answer is long-lived (runs on the stream threads).
  std::function<bool(const RequestHead&)> is_stream;
};

struct TransportStats {
  std::uint64_t connections = 0;                 // accepted
  std::uint64_t requests = 0;                    // read whole and handed to a handler
  std::map<std::string, std::uint64_t> refused;  // by error code, before any handler ran
  std::size_t open = 0;                          // connections open now
  std::size_t streams = 0;                       // stream threads busy now
};

// {"error": {"code", "message", "field"}}: the one error shape (an empty field is null).
nlohmann::json error_json(const std::string& code, const std::string& message,
                          const std::string& field = "");

class HttpService {
 public:
  // Called once, before the socket is bound, to install handlers on the server.
  using Routes = std::function<void(httplib::Server&)>;

  explicit HttpService(const HttpOptions& options, const Routes& routes = {},
                       Admission admission = {});
  ~HttpService();
  HttpService(const HttpService&) = delete;
  HttpService& operator=(const HttpService&) = delete;

  int port() const;
  const std::string& host() const;
  void stop();  // stops listening and joins the handlers; idempotent

  // Whether the client of a request being answered is still connected (handlers poll it to
  // stop work nobody waits for).
  bool client_connected(const httplib::Request& req) const;
  TransportStats stats() const;

  // Answers raw request bytes through the whole transport (gate, admission, routes) over a
  // socket pair instead of the network, and returns the raw answer: for in-process fuzzing.
  std::string handle_raw(std::string_view request);

 private:
  struct State;
  std::unique_ptr<State> state_;
};

std::string httplib_version();
std::string json_version();

}  // namespace tilf::server
