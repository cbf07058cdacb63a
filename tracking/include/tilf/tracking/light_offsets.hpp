#pragma once
// Marker → light offsets measured instead of typed (tilf calibrate lights): with the lamps where
// the scene (or the capture's SLF) has them, each marker's pose is taken from the tracker's
// frames into the scene frame through the calibrated camera, and the light's position and
// direction are expressed in the marker's frame. A planar tag has two pose solutions
// (tag_pose.hpp); the one with the lower reprojection error summed over the frames is taken, and
// how clearly it won is reported (ambiguity: the other's error over the chosen one's; near 1:
// turn the tag more towards the camera or bring it closer).
#include <tilf/capture/frame_source.hpp>
#include <tilf/render/light.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <span>
#include <string>
#include <vector>

namespace tilf::tracking {

struct MeasuredOffset {
  int id = 0;
  std::string light;
  Vec3 light_offset{0.0f};     // marker frame (m)
  Vec3 light_direction{0.0f};  // marker frame, unit
  int frames = 0;              // frames that saw the marker
  double rms_px = 0.0;         // of the chosen solution, mean over the frames
  double ambiguity = 0.0;      // other solution's error / chosen one's (≥ 1)
};

// One entry per marker of the config, in its order. Throws std::runtime_error naming the
// marker when no frame sees it, or when its light is not among lights.
std::vector<MeasuredOffset> measure_light_offsets(const TrackingConfig& config,
                                                  std::span<const capture::Frame> frames,
                                                  std::span<const Light> lights);

}  // namespace tilf::tracking
