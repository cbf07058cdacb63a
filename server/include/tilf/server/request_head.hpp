#pragma once
// The framing of one HTTP/1.1 request as it arrives from the network, judged before any
// handler sees it (RFC 9112): the head (request line and header lines) within byte and line
// limits, the body's length from Content-Length or chunked framing, and nothing ambiguous
// (both framings, differing lengths, folded lines), which is where request smuggling lives.
// Pure functions over bytes: the connection gate feeds them what it has read so far.
#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace tilf::server {

struct FramingLimits {
  std::size_t max_head_bytes = 16384;  // request line and headers, with their line ends
  std::size_t max_headers = 100;       // header lines
  std::size_t max_body_bytes = 65536;  // decoded body (chunked framing does not count)
};

// One end of a connection: numeric address (as httplib's remote_addr) and port; an empty
// address for a socket that is not IP (a socket pair).
struct Endpoint {
  std::string address;
  int port = 0;
};

// A refusal before routing: an HTTP status and a sentence for the client.
struct Refusal {
  int status = 400;
  std::string code;     // the error code of the JSON error shape ("header_too_large", …)
  std::string field;    // the header or part at fault ("" if none)
  std::string message;  // for the client; never echoes more than a short, printable excerpt
};

struct RequestHead {
  std::string method, target, version;
  std::vector<std::pair<std::string, std::string>> headers;  // in order, values trimmed
  std::size_t head_bytes = 0;                                // through the empty line
  std::optional<std::uint64_t> content_length;
  bool chunked = false;

  // The first value of a header (names compare case-insensitively), nullptr if absent.
  const std::string* header(std::string_view name) const;
  std::size_t count(std::string_view name) const;
  // The target's path, before any '?'.
  std::string_view path() const;
};

struct HeadScan {
  enum class State { Incomplete, Complete, Refused } state = State::Incomplete;
  RequestHead head;  // Complete
  Refusal refusal;   // Refused
};

// Looks for one complete request head at the start of bytes. Incomplete while the empty line
// has not arrived and the limits still hold.
HeadScan scan_request_head(std::string_view bytes, const FramingLimits& limits);

// The body rules that do not depend on the route: a method that carries a body (POST, PUT,
// PATCH) needs Content-Length or chunked framing (411), a declared length within the limit
// (413).
std::optional<Refusal> check_body_framing(const RequestHead& head, const FramingLimits& limits);

// Follows a chunked body as its bytes arrive, counting the decoded size against a limit.
// Trailer fields are refused: the handlers' reader expects the empty line after the last chunk.
class ChunkedBody {
 public:
  explicit ChunkedBody(std::size_t max_body_bytes) : max_body_(max_body_bytes) {}

  enum class State { Incomplete, Complete, Refused };
  // body: every byte of the body received so far (from the first chunk-size line on); scans
  // only what it has not seen before.
  State feed(std::string_view body);
  std::size_t framed_bytes() const { return pos_; }  // Complete: the body's bytes on the wire
  std::size_t decoded_bytes() const { return decoded_; }
  const Refusal& refusal() const { return refusal_; }

 private:
  State refuse(int status, std::string code, std::string message);

  enum class Part { Size, Data, DataEnd, Trailer, Done } part_ = Part::Size;
  std::size_t max_body_;
  std::size_t pos_ = 0;        // bytes consumed
  std::size_t remaining_ = 0;  // of the current chunk's data
  std::size_t decoded_ = 0;
  Refusal refusal_;
};

}  // namespace tilf::server
