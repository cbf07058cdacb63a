#pragma once
// What opening a frame-source URI fails with ("" when it opens): the frame-source tests check
// that each bad URI is refused with a message that names the problem.
#include <tilf/capture/frame_source.hpp>

#include <string>

namespace tilf::capture::test {

inline std::string open_error(const std::string& uri) {
  try {
    open_frame_source(uri);
  } catch (const FrameSourceError& e) {
    return e.what();
  }
  return "";
}

}  // namespace tilf::capture::test
