// libFuzzer target: frame-source URIs (parse_frame_source_uri), then the options of the URI's
// scheme, as `tilf track --source` and POST /v1/sessions interpret them before opening
// anything. Nothing is opened here.
#include <tilf/capture/frame_source_uri.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  try {
    const tilf::capture::FrameSourceUri uri =
        tilf::capture::parse_frame_source_uri(tilf::fuzz::text(data, size));
    if (uri.scheme == "v4l2") {
      (void)tilf::capture::v4l2_options(uri);
    } else if (uri.scheme == "libcamera") {
      (void)tilf::capture::libcamera_options(uri);
    } else if (uri.scheme == "replay") {
      (void)tilf::capture::replay_options(uri);
    }
  } catch (const std::exception&) {
  }
  return 0;
}
