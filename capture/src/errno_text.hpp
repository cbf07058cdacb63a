#pragma once
// The text of a system error number, for the V4L2 device and frame source's messages.
#include <cstring>
#include <string>

namespace tilf::capture::detail {

inline std::string errno_text(int err) {
  return std::string(std::strerror(err)) + " (errno " + std::to_string(err) + ")";
}

}  // namespace tilf::capture::detail
