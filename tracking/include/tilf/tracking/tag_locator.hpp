#pragma once
// Where an AprilTag is in the scene frame, seen by the tracker camera of a tracking config:
// a probe stand's tag gives the probe's position (tilf capture probes --pose tag:ID). Each
// frame's tag pose (estimate_tag_poses, the camera's intrinsics scaled to the frame) is taken
// to the scene frame through the camera's pose; the point offset from the tag's centre (the
// ball's centre, in the tag's frame) is averaged over the frames that see the tag. The two
// planar pose solutions differ in rotation, hardly in the tag's centre: an offset along the
// tag's face is as good as the rotation, the centre itself as good as the corners.
#include <tilf/capture/frame_source.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <span>

namespace tilf::tracking {

struct TagLocation {
  Vec3 position{0.0f};        // the offset point, scene frame (m)
  int frames = 0;             // frames that saw the tag
  double spread = 0.0;        // RMS distance of the frames' positions from their mean (m)
  double distance = 0.0;      // mean camera distance (m)
  double reprojection = 0.0;  // mean RMS corner reprojection error (px)
};

// id: the tag's id in the config's detector family; size: the tag's black square edge (m),
// or ≤ 0 for the config's (the marker's own when the id is a configured marker, else
// marker_size); offset: the point located, in AprilTag's tag frame (x right, y down, z into
// the tag). Detections below the config's decision-margin gate are ignored. Throws
// std::runtime_error naming the tag when no frame sees it, std::invalid_argument for an empty
// frame list or a bad size.
TagLocation locate_tag(const TrackingConfig& config, std::span<const capture::Frame> frames, int id,
                       double size = 0.0, const Vec3& offset = Vec3(0.0f));

}  // namespace tilf::tracking
