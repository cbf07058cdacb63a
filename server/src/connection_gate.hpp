#pragma once
// The connection gate: every accepted socket is read by one poller thread until it holds a
// whole request (head and body within FramingLimits, inside the request deadline), and only
// then does a handler thread run httplib on the buffered bytes. So a slow or idle client
// costs a file descriptor and a buffer, never a thread; open connections are capped in total
// and per client address; and a request is refused (token, Host, Origin, framing) from its
// head, before its body is read. Timeline streams run on their own threads, so they cannot
// take the request threads.
#include <httplib.h>
#include <tilf/render/unique_fd.hpp>
#include <tilf/server/request_head.hpp>

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

namespace tilf::server {

struct GateOptions {
  FramingLimits framing;
  std::chrono::milliseconds request_timeout{10000};  // first byte to last byte of a request
  std::chrono::milliseconds keep_alive{2000};        // idle between requests
  std::chrono::milliseconds write_timeout{5000};     // one blocked write of an answer
  std::size_t keep_alive_requests = 100;             // per connection
  std::size_t max_connections = 512;
  std::size_t max_connections_per_client = 64;  // per remote address
  std::size_t request_threads = 8;
  std::size_t stream_threads = 128;  // long-lived answers (is_stream); more get 503
};

struct GateCallbacks {
  // Route-level rules on the head (token, Host, Origin, Content-Type); local: the address
  // and port the client connected to. nullopt: admitted.
  std::function<std::optional<Refusal>(const RequestHead&, const Endpoint& local)> admit;
  // Whether the request's answer is long-lived (a stream) and runs on the stream threads.
  std::function<bool(const RequestHead&)> is_stream;
  // Answers the buffered request on strm; returns whether the connection may stay open.
  std::function<bool(httplib::Stream& strm, bool close_connection)> serve;
  // The body of a refusal (the service's JSON error shape).
  std::function<std::string(const Refusal&)> error_body;
};

struct GateStats {
  std::uint64_t accepted = 0;                    // connections
  std::uint64_t requests = 0;                    // handed to a handler thread
  std::map<std::string, std::uint64_t> refused;  // by refusal code
  std::size_t open = 0;                          // connections now
  std::size_t streams = 0;                       // stream threads busy now
};

class ConnectionGate {
 public:
  ConnectionGate(const GateOptions& options, GateCallbacks callbacks);
  ~ConnectionGate();  // stop()
  ConnectionGate(const ConnectionGate&) = delete;
  ConnectionGate& operator=(const ConnectionGate&) = delete;

  // Takes ownership of an accepted socket (called by the accepting thread; returns at once).
  void adopt(int fd);
  // Closes every waiting connection, lets the handlers finish, joins all threads.
  void stop();

  // Whether the client of the request being answered on (address, port) is still there:
  // false once it has closed or reset its connection. Handlers poll it to cancel work.
  bool client_connected(const std::string& address, int port) const;
  GateStats stats() const;

  struct Connection;

 private:
  void poll_loop();
  void read_ready(Connection& c);
  void advance(std::shared_ptr<Connection>& c);
  void dispatch(std::shared_ptr<Connection> c, bool stream);
  void serve(std::shared_ptr<Connection> c, bool stream);
  std::size_t read_cap() const;
  void refuse(Connection& c, const Refusal& r);
  void count_refusal(const std::string& code);
  void give_back(const std::shared_ptr<Connection>& c);
  void release_client(const std::string& address);

  const GateOptions options_;
  const GateCallbacks callbacks_;
  std::atomic<bool> stopping_{false};
  const WakeFd wake_;  // the poller's inbox has connections, or stop

  mutable std::mutex mutex_;                         // everything below
  std::vector<std::shared_ptr<Connection>> inbox_;   // adopted or given back
  std::map<std::string, std::size_t> per_client_;    // open connections by address
  std::map<std::pair<std::string, int>, int> busy_;  // peers being answered → socket
  std::size_t open_ = 0, streams_ = 0;
  std::uint64_t accepted_ = 0, requests_ = 0;
  std::map<std::string, std::uint64_t> refused_;

  std::unique_ptr<httplib::ThreadPool> requests_pool_, streams_pool_;
  std::thread poller_;
};

}  // namespace tilf::server
