#pragma once
// The HTTP transport of the service (cpp-httplib). It owns its listening thread: constructed
// bound and serving, stopped and joined by the destructor. Routes come from the caller
// (ApiService); without them it answers /v1/health and gives JSON errors.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

namespace httplib {
class Server;
}

namespace tilf::server {

struct HttpOptions {
  std::string host = "127.0.0.1";  // loopback by default (DESIGN.md §7)
  int port = 0;                    // 0: an ephemeral port chosen by the kernel
  int threads = 4;                 // handler pool size (each open connection holds one)
  // An idle keep-alive connection holds a pool thread this long, and stop() can wait as long
  // for it (httplib polls idle connections without looking at the listener).
  int keep_alive_seconds = 2;
  int keep_alive_requests = 100;       // per connection, then the server closes it
  std::size_t max_body_bytes = 65536;  // larger request bodies get 413
};

class HttpService {
 public:
  // Called once, before the socket is bound, to install handlers on the server.
  using Routes = std::function<void(httplib::Server&)>;

  explicit HttpService(const HttpOptions& options, const Routes& routes = {});
  ~HttpService();
  HttpService(const HttpService&) = delete;
  HttpService& operator=(const HttpService&) = delete;

  int port() const;
  const std::string& host() const;
  void stop();  // stops listening and joins the handlers; idempotent

 private:
  struct State;
  std::unique_ptr<State> state_;
};

std::string httplib_version();
std::string json_version();

}  // namespace tilf::server
