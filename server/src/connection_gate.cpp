// The connection gate (connection_gate.hpp): one poller reads requests whole, handler threads
// answer them.
#include "connection_gate.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>

#include <fcntl.h>
#include <algorithm>
#include <array>
#include <cerrno>

namespace tilf::server {
namespace {

using Clock = std::chrono::steady_clock;

Endpoint endpoint_of(int fd, bool local) {
  sockaddr_storage addr{};
  socklen_t len = sizeof addr;
  const int rc = local ? ::getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len)
                       : ::getpeername(fd, reinterpret_cast<sockaddr*>(&addr), &len);
  Endpoint p;
  if (rc != 0) return p;
  std::array<char, INET6_ADDRSTRLEN> text{};
  if (addr.ss_family == AF_INET) {
    const auto* a = reinterpret_cast<const sockaddr_in*>(&addr);
    ::inet_ntop(AF_INET, &a->sin_addr, text.data(), text.size());
    p.port = ntohs(a->sin_port);
  } else if (addr.ss_family == AF_INET6) {
    const auto* a = reinterpret_cast<const sockaddr_in6*>(&addr);
    ::inet_ntop(AF_INET6, &a->sin6_addr, text.data(), text.size());
    p.port = ntohs(a->sin6_port);
  }
  p.address = text.data();
  return p;
}

const char* reason_phrase(int status) {
  switch (status) {
    case 400:
      return "Bad Request";
    case 401:
      return "Unauthorized";
    case 403:
      return "Forbidden";
    case 408:
      return "Request Timeout";
    case 411:
      return "Length Required";
    case 413:
      return "Payload Too Large";
    case 415:
      return "Unsupported Media Type";
    case 416:
      return "Range Not Satisfiable";
    case 421:
      return "Misdirected Request";
    case 431:
      return "Request Header Fields Too Large";
    case 501:
      return "Not Implemented";
    case 503:
      return "Service Unavailable";
    case 505:
      return "HTTP Version Not Supported";
    default:
      return "Error";
  }
}

// Sends what the socket takes now; a refusal is small, and a client that does not read it
// loses it.
void send_now(int fd, const std::string& bytes) {
  std::size_t sent = 0;
  while (sent < bytes.size()) {
    const ssize_t n =
        ::send(fd, bytes.data() + sent, bytes.size() - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return;
    sent += static_cast<std::size_t>(n);
  }
}

std::string refusal_bytes(const Refusal& r, const std::string& body) {
  std::string out =
      "HTTP/1.1 " + std::to_string(r.status) + " " + reason_phrase(r.status) +
      "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
      "\r\nConnection: close\r\n";
  if (r.status == 401) out += "WWW-Authenticate: Bearer\r\n";
  if (r.status == 503) out += "Retry-After: 1\r\n";
  return out + "\r\n" + body;
}

}  // namespace

struct ConnectionGate::Connection {
  UniqueFd fd;
  Endpoint peer, local;
  std::string in;  // received and not yet answered
  std::optional<RequestHead> head;
  std::optional<ChunkedBody> chunked;
  std::size_t request_bytes = 0;  // of the complete request at the front of `in`
  std::size_t served = 0;
  Clock::time_point deadline;
  bool draining = false;     // refused: discard what still arrives, then close
  bool peer_closed = false;  // end of stream read: answer what is buffered, then close
  std::size_t drained = 0;
};

namespace {

// httplib's view of one buffered request: reads see exactly its bytes, writes go to the
// socket within the write timeout.
class GatedStream final : public httplib::Stream {
 public:
  GatedStream(const ConnectionGate::Connection& c, std::string_view request,
              std::chrono::milliseconds write_timeout)
      : c_(c), request_(request), write_timeout_(write_timeout) {}

  bool is_readable() const override { return pos_ < request_.size(); }

  // Whether the client can still take data: false once it has closed or reset, or when its
  // socket stays full for the whole write timeout.
  bool is_writable() const override {
    pollfd p{c_.fd.get(), POLLOUT | POLLRDHUP, 0};
    const int rc = ::poll(&p, 1, static_cast<int>(write_timeout_.count()));
    return rc > 0 && (p.revents & (POLLHUP | POLLERR | POLLRDHUP)) == 0 && (p.revents & POLLOUT);
  }

  ssize_t read(char* ptr, std::size_t size) override {
    const std::size_t n = std::min(size, request_.size() - pos_);
    std::copy_n(request_.data() + pos_, n, ptr);
    pos_ += n;
    return static_cast<ssize_t>(n);
  }

  ssize_t write(const char* ptr, std::size_t size) override {
    const auto deadline = Clock::now() + write_timeout_;
    std::size_t sent = 0;
    while (sent < size) {
      const ssize_t n = ::send(c_.fd.get(), ptr + sent, size - sent, MSG_NOSIGNAL | MSG_DONTWAIT);
      if (n > 0) {
        sent += static_cast<std::size_t>(n);
        continue;
      }
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) {
        const auto left =
            std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
        pollfd p{c_.fd.get(), POLLOUT, 0};
        if (left.count() <= 0 || ::poll(&p, 1, static_cast<int>(left.count())) <= 0) return -1;
        continue;
      }
      return -1;
    }
    return static_cast<ssize_t>(size);
  }

  void get_remote_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.peer.address;
    port = c_.peer.port;
  }
  void get_local_ip_and_port(std::string& ip, int& port) const override {
    ip = c_.local.address;
    port = c_.local.port;
  }
  socket_t socket() const override { return c_.fd.get(); }

 private:
  const ConnectionGate::Connection& c_;
  const std::string_view request_;
  const std::chrono::milliseconds write_timeout_;
  std::size_t pos_ = 0;
};

}  // namespace

ConnectionGate::ConnectionGate(const GateOptions& options, GateCallbacks callbacks)
    : options_(options), callbacks_(std::move(callbacks)) {
  requests_pool_ =
      std::make_unique<httplib::ThreadPool>(std::max<std::size_t>(1, options.request_threads));
  streams_pool_ =
      std::make_unique<httplib::ThreadPool>(std::max<std::size_t>(1, options.stream_threads));
  poller_ = std::thread([this] { poll_loop(); });
}

ConnectionGate::~ConnectionGate() {
  stop();
}

void ConnectionGate::stop() {
  if (stopping_.exchange(true)) return;
  wake_.signal();
  poller_.join();
  requests_pool_->shutdown();  // queued requests are still answered (with Connection: close)
  streams_pool_->shutdown();
  const std::lock_guard lock(mutex_);
  inbox_.clear();
}

void ConnectionGate::adopt(int fd) {
  auto c = std::make_shared<Connection>();
  c->fd.reset(fd);
  if (stopping_) return;
  ::fcntl(fd, F_SETFL, ::fcntl(fd, F_GETFL) | O_NONBLOCK);
  c->peer = endpoint_of(fd, false);
  c->local = endpoint_of(fd, true);
  c->deadline = Clock::now() + options_.request_timeout;
  {
    const std::lock_guard lock(mutex_);
    ++accepted_;
    std::optional<Refusal> full;
    if (open_ >= options_.max_connections) {
      full = Refusal{503, "too_many_connections", "",
                     "the service has " + std::to_string(options_.max_connections) +
                         " connections open; try again"};
    } else if (per_client_[c->peer.address] >= options_.max_connections_per_client) {
      full = Refusal{503, "too_many_connections", "",
                     "this address has " + std::to_string(options_.max_connections_per_client) +
                         " connections open; close some"};
    }
    if (full) {
      ++refused_[full->code];
      if (per_client_[c->peer.address] == 0) per_client_.erase(c->peer.address);
      send_now(fd, refusal_bytes(*full, callbacks_.error_body(*full)));
      ::shutdown(fd, SHUT_WR);
      return;  // closed by c's destructor
    }
    ++open_;
    ++per_client_[c->peer.address];
    inbox_.push_back(std::move(c));
  }
  wake_.signal();
}

void ConnectionGate::release_client(const std::string& address) {
  const std::lock_guard lock(mutex_);
  --open_;
  if (const auto it = per_client_.find(address); it != per_client_.end() && --it->second == 0)
    per_client_.erase(it);
}

void ConnectionGate::count_refusal(const std::string& code) {
  const std::lock_guard lock(mutex_);
  ++refused_[code];
}

void ConnectionGate::refuse(Connection& c, const Refusal& r) {
  count_refusal(r.code);
  send_now(c.fd.get(), refusal_bytes(r, callbacks_.error_body(r)));
  ::shutdown(c.fd.get(), SHUT_WR);
  // Closing with unread bytes would reset the connection and could destroy the answer in
  // flight: read and drop what still comes for a moment first.
  c.draining = true;
  c.in.clear();
  c.deadline = Clock::now() + std::chrono::milliseconds(500);
}

void ConnectionGate::poll_loop() {
  std::vector<std::shared_ptr<Connection>> waiting;
  std::vector<pollfd> fds;
  const auto close_connection = [this](std::shared_ptr<Connection>& c) {
    release_client(c->peer.address);
    c.reset();
  };
  while (!stopping_) {
    fds.clear();
    fds.push_back({wake_.fd(), POLLIN, 0});
    auto next = Clock::now() + std::chrono::seconds(1);
    for (const auto& c : waiting) {
      fds.push_back({c->fd.get(), static_cast<short>(c->peer_closed ? 0 : POLLIN), 0});
      next = std::min(next, c->deadline);
    }
    const auto wait = std::chrono::duration_cast<std::chrono::milliseconds>(next - Clock::now());
    ::poll(fds.data(), fds.size(), static_cast<int>(std::max<std::int64_t>(0, wait.count()) + 1));
    if (fds[0].revents & POLLIN) wake_.clear();

    const auto now = Clock::now();
    for (std::size_t i = 0; i < waiting.size(); ++i) {
      auto& c = waiting[i];
      if (fds[i + 1].revents != 0) read_ready(*c);
      if (!c->fd) {
        close_connection(c);
        continue;
      }
      if (c->draining) {
        if (now >= c->deadline || c->peer_closed) close_connection(c);
        continue;
      }
      if (now >= c->deadline) {
        if (c->in.empty() && c->served > 0) {
          close_connection(c);  // idle keep-alive: closed without a word
        } else {
          refuse(*c, {408, "request_timeout", "",
                      "the request did not arrive whole within " +
                          std::to_string(options_.request_timeout.count()) + " ms"});
        }
        continue;
      }
      advance(c);  // may hand c to a handler thread (then c is empty here)
      if (c && c->peer_closed && !c->draining) close_connection(c);  // an unfinished request
    }
    std::erase_if(waiting, [](const auto& c) { return !c; });
    {
      const std::lock_guard lock(mutex_);
      for (auto& c : inbox_)
        waiting.push_back(std::move(c));
      inbox_.clear();
    }
    // Given-back connections may already hold the next (pipelined) request.
    for (auto& c : waiting)
      if (c && !c->draining && !c->in.empty() && !c->head) advance(c);
    std::erase_if(waiting, [](const auto& c) { return !c; });
  }
  for (auto& c : waiting)
    close_connection(c);
  const std::lock_guard lock(mutex_);
  for (auto& c : inbox_) {
    --open_;
    if (const auto it = per_client_.find(c->peer.address);
        it != per_client_.end() && --it->second == 0) {
      per_client_.erase(it);
    }
  }
  inbox_.clear();
}

// One request's worth with room for its chunk framing: a request whose bytes on the wire
// exceed it is refused (1-byte chunks cost 6 bytes each).
std::size_t ConnectionGate::read_cap() const {
  return options_.framing.max_head_bytes + 2 * options_.framing.max_body_bytes + 8192;
}

// Reads what has arrived; on end of stream or error the socket is closed (fd reset).
void ConnectionGate::read_ready(Connection& c) {
  std::array<char, 16384> buf{};
  const std::size_t cap = read_cap();
  for (int rounds = 0; rounds < 8; ++rounds) {
    const ssize_t n = ::recv(c.fd.get(), buf.data(), buf.size(), MSG_DONTWAIT);
    if (n > 0) {
      if (c.draining) {
        c.drained += static_cast<std::size_t>(n);
        if (c.drained > (1u << 20)) c.fd.reset();
        continue;
      }
      if (c.in.empty() && !c.head) c.deadline = Clock::now() + options_.request_timeout;
      c.in.append(buf.data(), static_cast<std::size_t>(n));
      if (c.in.size() > cap) return;
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) return;
    if (n == 0) {
      c.peer_closed = true;  // a half-close still gets the answer to a whole request
    } else {
      c.fd.reset();  // reset by the peer
    }
    return;
  }
}

void ConnectionGate::advance(std::shared_ptr<Connection>& c) {
  if (c->draining || c->in.empty()) return;
  const FramingLimits& limits = options_.framing;
  if (c->in.size() > read_cap()) {
    return refuse(*c, {413, "payload_too_large", "Transfer-Encoding",
                       "the request's framing exceeds " + std::to_string(read_cap()) + " bytes"});
  }
  if (!c->head) {
    HeadScan scan = scan_request_head(c->in, limits);
    if (scan.state == HeadScan::State::Incomplete) return;
    if (scan.state == HeadScan::State::Refused) return refuse(*c, scan.refusal);
    if (const auto r = check_body_framing(scan.head, limits)) return refuse(*c, *r);
    if (callbacks_.admit) {
      if (const auto r = callbacks_.admit(scan.head, c->local)) return refuse(*c, *r);
    }
    c->head = std::move(scan.head);
    if (c->head->chunked) c->chunked.emplace(limits.max_body_bytes);
  }
  const std::string_view body = std::string_view(c->in).substr(c->head->head_bytes);
  std::size_t body_bytes = 0;
  if (c->chunked) {
    const ChunkedBody::State state = c->chunked->feed(body);
    if (state == ChunkedBody::State::Incomplete) return;
    if (state == ChunkedBody::State::Refused) return refuse(*c, c->chunked->refusal());
    body_bytes = c->chunked->framed_bytes();
  } else {
    body_bytes = static_cast<std::size_t>(c->head->content_length.value_or(0));
    if (body.size() < body_bytes) return;
  }
  c->request_bytes = c->head->head_bytes + body_bytes;
  const bool stream = callbacks_.is_stream && callbacks_.is_stream(*c->head);
  {
    const std::lock_guard lock(mutex_);
    if (stream && streams_ >= options_.stream_threads) {
      ++refused_["too_many_streams"];
    } else {
      streams_ += stream ? 1 : 0;
      ++requests_;
      dispatch(std::move(c), stream);
      return;
    }
  }
  refuse(*c, {503, "unavailable", "",
              "too many open streams (" + std::to_string(options_.stream_threads) + ")"});
}

// Called with mutex_ held; the poller's slot is left empty (c moved from).
void ConnectionGate::dispatch(std::shared_ptr<Connection> c, bool stream) {
  (stream ? streams_pool_ : requests_pool_)->enqueue([this, c = std::move(c), stream] {
    serve(c, stream);
  });
}

void ConnectionGate::serve(std::shared_ptr<Connection> c, bool stream) {
  const std::pair<std::string, int> key{c->peer.address, c->peer.port};
  {
    const std::lock_guard lock(mutex_);
    busy_[key] = c->fd.get();
  }
  const bool last = stopping_ || c->peer_closed || c->served + 1 >= options_.keep_alive_requests;
  GatedStream strm(*c, std::string_view(c->in).substr(0, c->request_bytes), options_.write_timeout);
  bool keep = false;
  try {
    keep = callbacks_.serve(strm, last) && !last;
  } catch (...) {
    keep = false;  // httplib answers handler exceptions itself; anything else ends the connection
  }
  c->in.erase(0, c->request_bytes);
  c->head.reset();
  c->chunked.reset();
  c->request_bytes = 0;
  ++c->served;
  {
    const std::lock_guard lock(mutex_);
    busy_.erase(key);
    if (stream) --streams_;
  }
  if (keep && !stopping_) {
    give_back(c);
  } else {
    release_client(c->peer.address);
  }
}

void ConnectionGate::give_back(const std::shared_ptr<Connection>& c) {
  c->deadline = Clock::now() + (c->in.empty() ? options_.keep_alive : options_.request_timeout);
  {
    const std::lock_guard lock(mutex_);
    inbox_.push_back(c);
  }
  wake_.signal();
}

bool ConnectionGate::client_connected(const std::string& address, int port) const {
  int fd = -1;
  {
    const std::lock_guard lock(mutex_);
    const auto it = busy_.find({address, port});
    if (it == busy_.end()) return false;
    fd = it->second;
  }
  pollfd p{fd, POLLIN | POLLRDHUP, 0};
  if (::poll(&p, 1, 0) <= 0) return true;
  if (p.revents & (POLLHUP | POLLERR | POLLRDHUP)) return false;
  char byte = 0;
  return ::recv(fd, &byte, 1, MSG_PEEK | MSG_DONTWAIT) != 0;  // 0: the peer has closed
}

GateStats ConnectionGate::stats() const {
  const std::lock_guard lock(mutex_);
  return {accepted_, requests_, refused_, open_, streams_};
}

}  // namespace tilf::server
