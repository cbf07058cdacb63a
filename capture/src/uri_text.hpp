#pragma once
// A message about a frame-source URI as it is shown: control characters (a raw newline, NUL,
// ESC) as %XX, since the text goes into logs and HTTP answers and must not forge lines there.
#include <string>
#include <string_view>

namespace tilf::capture::detail {

inline bool is_control_char(char c) {
  const auto u = static_cast<unsigned char>(c);
  return u < 0x20 || u == 0x7f;
}

inline std::string printable(std::string_view text) {
  static constexpr char kHex[] = "0123456789ABCDEF";
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    if (!is_control_char(c)) {
      out += c;
      continue;
    }
    const auto u = static_cast<unsigned char>(c);
    out += '%';
    out += kHex[u >> 4];
    out += kHex[u & 15];
  }
  return out;
}

}  // namespace tilf::capture::detail
