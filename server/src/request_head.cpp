// Request framing: the head's lines, the body's length (request_head.hpp).
#include <tilf/server/request_head.hpp>

#include <algorithm>
#include <cctype>
#include <charconv>

namespace tilf::server {
namespace {

bool iequals(std::string_view a, std::string_view b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin(), [](char x, char y) {
           return std::tolower(static_cast<unsigned char>(x)) ==
                  std::tolower(static_cast<unsigned char>(y));
         });
}

// RFC 9110 token characters (method and header names).
bool is_tchar(char c) {
  return std::isalnum(static_cast<unsigned char>(c)) ||
         std::string_view("!#$%&'*+-.^_`|~").find(c) != std::string_view::npos;
}

bool is_token(std::string_view s) {
  return !s.empty() && std::all_of(s.begin(), s.end(), is_tchar);
}

// Visible characters and tabs only: no CR, LF, NUL or other controls inside a line.
bool is_field_text(std::string_view s) {
  return std::all_of(s.begin(), s.end(), [](char c) {
    const auto u = static_cast<unsigned char>(c);
    return u == '\t' || (u >= 0x20 && u != 0x7f);
  });
}

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t'))
    s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t'))
    s.remove_suffix(1);
  return s;
}

HeadScan refused(int status, std::string code, std::string field, std::string message) {
  HeadScan scan;
  scan.state = HeadScan::State::Refused;
  scan.refusal = {status, std::move(code), std::move(field), std::move(message)};
  return scan;
}

HeadScan bad_request(std::string field, std::string message) {
  return refused(400, "bad_request", std::move(field), std::move(message));
}

HeadScan too_large(const FramingLimits& limits, bool by_lines) {
  return refused(
      431, "header_too_large", "",
      by_lines ? "the request has more than " + std::to_string(limits.max_headers) + " header lines"
               : "the request line and headers exceed " + std::to_string(limits.max_head_bytes) +
                     " bytes");
}

// The request line and the header lines of a head that ends in an empty line.
HeadScan parse_head(std::string_view head) {
  HeadScan scan;
  RequestHead& r = scan.head;
  r.head_bytes = head.size();
  std::size_t pos = 0;
  const auto next_line = [&](std::string_view& line) {
    const auto end = head.find("\r\n", pos);
    line = head.substr(pos, end - pos);
    pos = end + 2;
  };
  std::string_view line;
  next_line(line);
  const auto sp1 = line.find(' ');
  const auto sp2 = sp1 == std::string_view::npos ? sp1 : line.find(' ', sp1 + 1);
  if (sp2 == std::string_view::npos || line.find(' ', sp2 + 1) != std::string_view::npos)
    return bad_request("", "the request line is not 'METHOD target HTTP/1.1'");
  r.method = line.substr(0, sp1);
  r.target = line.substr(sp1 + 1, sp2 - sp1 - 1);
  r.version = line.substr(sp2 + 1);
  if (!is_token(r.method)) return bad_request("", "the request method is not a token");
  if (r.target.empty() || r.target.front() != '/' || !is_field_text(r.target) ||
      r.target.find_first_of(" \t") != std::string::npos) {
    return bad_request("", "the request target is not an absolute path");
  }
  if (r.version != "HTTP/1.1" && r.version != "HTTP/1.0")
    return refused(505, "version_not_supported", "", "only HTTP/1.1 and HTTP/1.0 are served");
  while (pos + 2 < head.size()) {
    next_line(line);
    if (line.front() == ' ' || line.front() == '\t')
      return bad_request("", "folded header lines are not accepted");
    const auto colon = line.find(':');
    if (colon == std::string_view::npos || !is_token(line.substr(0, colon)))
      return bad_request("", "a header line is not 'Name: value'");
    const std::string_view value = trim(line.substr(colon + 1));
    if (!is_field_text(value))
      return bad_request(std::string(line.substr(0, colon)), "a header value holds control bytes");
    r.headers.emplace_back(line.substr(0, colon), value);
  }

  // The body's framing: exactly one way to know where the request ends.
  for (const auto& [name, value] : r.headers) {
    if (!iequals(name, "Content-Length")) continue;
    std::uint64_t n = 0;
    const auto [ptr, ec] = std::from_chars(value.data(), value.data() + value.size(), n);
    if (value.empty() || ec != std::errc() || ptr != value.data() + value.size())
      return bad_request("Content-Length", "Content-Length is not a byte count");
    if (r.content_length && *r.content_length != n)
      return bad_request("Content-Length", "Content-Length is given twice, differently");
    r.content_length = n;
  }
  if (const std::size_t te = r.count("Transfer-Encoding"); te > 0) {
    if (te > 1 || !iequals(*r.header("Transfer-Encoding"), "chunked")) {
      return refused(501, "not_implemented", "Transfer-Encoding",
                     "Transfer-Encoding: only 'chunked' is accepted");
    }
    if (r.version != "HTTP/1.1")
      return bad_request("Transfer-Encoding", "chunked framing needs HTTP/1.1");
    if (r.content_length)
      return bad_request("Transfer-Encoding", "give Content-Length or chunked framing, not both");
    r.chunked = true;
  }
  // One range at most: many small ranges turn a small answer into a large one.
  if (const std::string* range = r.header("Range");
      range != nullptr && (r.count("Range") > 1 || range->find(',') != std::string::npos)) {
    return refused(416, "range_not_satisfiable", "Range", "Range: at most one range per request");
  }
  scan.state = HeadScan::State::Complete;
  return scan;
}

}  // namespace

const std::string* RequestHead::header(std::string_view name) const {
  for (const auto& [n, v] : headers)
    if (iequals(n, name)) return &v;
  return nullptr;
}

std::size_t RequestHead::count(std::string_view name) const {
  return static_cast<std::size_t>(std::count_if(
      headers.begin(), headers.end(), [&](const auto& h) { return iequals(h.first, name); }));
}

std::string_view RequestHead::path() const {
  const std::string_view t = target;
  return t.substr(0, t.find('?'));
}

HeadScan scan_request_head(std::string_view bytes, const FramingLimits& limits) {
  const auto end = bytes.find("\r\n\r\n");
  const std::size_t head_size = end == std::string_view::npos ? bytes.size() : end + 4;
  const std::string_view head = bytes.substr(0, head_size);
  if (head_size > limits.max_head_bytes) return too_large(limits, false);
  // Line ends are CRLF only: a bare LF is read as a line end by some parsers and not by
  // others, so it is refused rather than guessed at.
  std::size_t lines = 0;
  for (std::size_t i = head.find('\n'); i != std::string_view::npos; i = head.find('\n', i + 1)) {
    if (i == 0 || head[i - 1] != '\r') return bad_request("", "a line ends in LF without CR");
    ++lines;
  }
  if (lines > limits.max_headers + 2) return too_large(limits, true);  // + request + empty line
  if (end == std::string_view::npos) return {};
  if (head.starts_with("\r\n")) return bad_request("", "the request starts with an empty line");
  return parse_head(head);
}

std::optional<Refusal> check_body_framing(const RequestHead& head, const FramingLimits& limits) {
  const bool carries_body = head.method == "POST" || head.method == "PUT" || head.method == "PATCH";
  if (carries_body && !head.content_length && !head.chunked) {
    return Refusal{411, "length_required", "Content-Length",
                   head.method + " needs Content-Length or chunked framing"};
  }
  if (head.content_length && *head.content_length > limits.max_body_bytes) {
    return Refusal{
        413, "payload_too_large", "Content-Length",
        "the request body is larger than " + std::to_string(limits.max_body_bytes) + " bytes"};
  }
  return std::nullopt;
}

ChunkedBody::State ChunkedBody::refuse(int status, std::string code, std::string message) {
  refusal_ = {status, std::move(code), "Transfer-Encoding", std::move(message)};
  return State::Refused;
}

ChunkedBody::State ChunkedBody::feed(std::string_view body) {
  constexpr std::size_t kMaxSizeLine = 4096;  // hex size and chunk extensions
  while (part_ != Part::Done) {
    const std::string_view rest = body.substr(std::min(pos_, body.size()));
    if (part_ == Part::Data) {
      const std::size_t take = std::min(remaining_, rest.size());
      pos_ += take;
      remaining_ -= take;
      if (remaining_ > 0) return State::Incomplete;
      part_ = Part::DataEnd;
      continue;
    }
    if (part_ == Part::DataEnd) {
      if (rest.size() < 2) return State::Incomplete;
      if (!rest.starts_with("\r\n"))
        return refuse(400, "bad_request", "a chunk's data does not end in CRLF");
      pos_ += 2;
      part_ = Part::Size;
      continue;
    }
    const auto eol = rest.find("\r\n");
    if (part_ == Part::Trailer) {
      if (rest.size() < 2) return State::Incomplete;
      if (!rest.starts_with("\r\n"))
        return refuse(400, "bad_request", "chunked trailer fields are not accepted");
      pos_ += 2;
      part_ = Part::Done;
      continue;
    }
    if (eol == std::string_view::npos) {
      if (rest.size() > kMaxSizeLine)
        return refuse(400, "bad_request", "a chunk-size line is too long");
      return State::Incomplete;
    }
    if (eol > kMaxSizeLine) return refuse(400, "bad_request", "a chunk-size line is too long");
    const std::string_view line = rest.substr(0, eol);
    const std::string_view hex = line.substr(0, line.find(';'));
    std::uint64_t size = 0;
    const auto [ptr, ec] = std::from_chars(hex.data(), hex.data() + hex.size(), size, 16);
    if (hex.empty() || hex.size() > 16 || ec != std::errc() || ptr != hex.data() + hex.size())
      return refuse(400, "bad_request", "a chunk size is not a hexadecimal number");
    if (size > max_body_ || decoded_ + size > max_body_) {
      return refuse(413, "payload_too_large",
                    "the request body is larger than " + std::to_string(max_body_) + " bytes");
    }
    pos_ += eol + 2;
    decoded_ += static_cast<std::size_t>(size);
    remaining_ = static_cast<std::size_t>(size);
    part_ = size == 0 ? Part::Trailer : Part::Data;
  }
  return State::Complete;
}

}  // namespace tilf::server
