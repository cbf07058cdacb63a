#pragma once
// The HTTP front of the service (cpp-httplib). It owns its listening thread: constructed
// bound and serving, stopped and joined by the destructor.
#include <cstdint>
#include <memory>
#include <string>

namespace tilf::server {

struct HttpOptions {
  std::string host = "127.0.0.1";  // loopback by default (DESIGN.md §7)
  int port = 0;                    // 0: an ephemeral port chosen by the kernel
  int threads = 4;                 // handler pool size
};

class HttpService {
 public:
  explicit HttpService(const HttpOptions& options);
  ~HttpService();
  HttpService(const HttpService&) = delete;
  HttpService& operator=(const HttpService&) = delete;

  int port() const;
  const std::string& host() const;
  void stop();

 private:
  struct State;
  std::unique_ptr<State> state_;
};

std::string httplib_version();
std::string json_version();

}  // namespace tilf::server
