#pragma once
// Raw HTTP/1.1 clients on loopback for the hardening tests: a TCP connection from any
// 127.x.y.z source address, whole sends, and one answer read back (head and Content-Length
// bytes) with its status. No HTTP library in between, so that a test can send what no
// well-behaved client would (no length, huge heads, bodies past the limit, a byte a second).
#include <arpa/inet.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <poll.h>
#include <sys/socket.h>
#include <tilf/render/unique_fd.hpp>

#include <algorithm>
#include <chrono>
#include <cstdint>
#include <string>
#include <string_view>

namespace tilf::server::test {

// A TCP connection to 127.0.0.1:port from source (another loopback address lets a test be
// many clients).
inline UniqueFd connect_to(int port, const std::string& source = "127.0.0.1") {
  UniqueFd fd(::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0));
  sockaddr_in from{};
  from.sin_family = AF_INET;
  ::inet_pton(AF_INET, source.c_str(), &from.sin_addr);
  ::bind(fd.get(), reinterpret_cast<sockaddr*>(&from), sizeof from);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<std::uint16_t>(port));
  ::inet_pton(AF_INET, "127.0.0.1", &to.sin_addr);
  if (::connect(fd.get(), reinterpret_cast<sockaddr*>(&to), sizeof to) != 0) return UniqueFd();
  const int one = 1;
  ::setsockopt(fd.get(), IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  return fd;
}

inline bool send_all(int fd, std::string_view bytes) {
  while (!bytes.empty()) {
    const ssize_t n = ::send(fd, bytes.data(), bytes.size(), MSG_NOSIGNAL);
    if (n <= 0) return false;
    bytes.remove_prefix(static_cast<std::size_t>(n));
  }
  return true;
}

// Whether out holds one whole answer (its head and Content-Length bytes).
inline bool whole_answer(const std::string& out) {
  const auto head_end = out.find("\r\n\r\n");
  if (head_end == std::string::npos) return false;
  const auto at = out.find("Content-Length: ");
  if (at == std::string::npos || at > head_end) return false;
  return out.size() >= head_end + 4 + std::stoul(out.substr(at + 16));
}

// Reads one answer: until it is whole, the peer closes or timeout passes.
inline std::string read_all(int fd,
                            std::chrono::milliseconds timeout = std::chrono::milliseconds(5000)) {
  using Clock = std::chrono::steady_clock;
  std::string out;
  const auto end = Clock::now() + timeout;
  char buf[8192];
  while (Clock::now() < end && !whole_answer(out)) {
    pollfd p{fd, POLLIN, 0};
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(end - Clock::now());
    if (::poll(&p, 1, static_cast<int>(std::max<std::int64_t>(1, left.count()))) <= 0) break;
    const ssize_t n = ::recv(fd, buf, sizeof buf, 0);
    if (n <= 0) break;
    out.append(buf, static_cast<std::size_t>(n));
  }
  return out;
}

inline int status_of(const std::string& answer) {
  if (!answer.starts_with("HTTP/1.1 ") || answer.size() < 12) return -1;
  return std::stoi(answer.substr(9, 3));
}

inline std::string host_header(int port) {
  return "Host: 127.0.0.1:" + std::to_string(port) + "\r\n";
}

// One raw request on a fresh connection; the answer's status.
inline int raw_status(int port, const std::string& request, std::string* answer = nullptr) {
  const UniqueFd fd = connect_to(port);
  if (!fd || !send_all(fd.get(), request)) return -1;
  const std::string a = read_all(fd.get());
  if (answer != nullptr) *answer = a;
  return status_of(a);
}

}  // namespace tilf::server::test
