#include <tilf/capture/frame_source.hpp>

#include "frame_source_openers.hpp"

namespace tilf::capture {

std::unique_ptr<FrameSource> open_frame_source(const std::string& uri) {
  const FrameSourceUri parsed = parse_frame_source_uri(uri);
  if (parsed.scheme == "v4l2") return open_v4l2_source(v4l2_options(parsed));
  if (parsed.scheme == "libcamera") return open_libcamera_source(libcamera_options(parsed));
  return open_replay_source(replay_options(parsed));  // the parser admits no other scheme
}

}  // namespace tilf::capture
