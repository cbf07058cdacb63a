// libFuzzer target: the calibration files a tracking config references (camera.json from
// `tilf calibrate intrinsics`, pose.json from `tilf calibrate pose`, a room's tags.json), read
// from disk by `tilf track`, `tilf calibrate` and the service's sessions. The first byte picks
// the reader; the rest is the file.
#include <tilf/tracking/camera_files.hpp>
#include <tilf/tracking/room_tags.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("calibration.json");
  if (size == 0) return 0;
  const auto& path = file.write(data + 1, size - 1);
  try {
    switch (data[0] % 3) {
      case 0:
        (void)tilf::tracking::read_camera_file(path);
        break;
      case 1:
        (void)tilf::tracking::read_pose_file(path);
        break;
      default:
        (void)tilf::tracking::load_room_tags(path);
        break;
    }
  } catch (const std::exception&) {
  }
  return 0;
}
