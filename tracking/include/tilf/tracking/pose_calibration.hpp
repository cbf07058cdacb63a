#pragma once
// The tracker camera's pose in the room from AprilTags at known places (room_tags.hpp): every
// corner of every sighting of a known tag, over all frames of a still camera, in one PnP
// problem. A RANSAC fit over the corners (SQPnP on minimal sets) finds the pose most tags
// agree on; a tag whose corners disagree with it (moved since it was measured, or misread) is
// left out; Levenberg–Marquardt refines on the rest. The uncertainty is the covariance of
// that least-squares fit, σ² (JᵀJ)⁻¹ with σ² from the residuals.
#include <tilf/capture/frame_source.hpp>
#include <tilf/tracking/camera_model.hpp>
#include <tilf/tracking/room_tags.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace tilf::tracking {

struct TagSighting {
  std::int64_t frame = 0;
  int id = 0;
  std::array<glm::dvec2, 4> corners{};  // OpenCV pixel convention (pose_corners)
};

struct PoseCalibrationOptions {
  double ransac_px = 2.0;  // a corner this far from the RANSAC pose is an outlier
  double tag_px = 2.0;     // a tag whose RMS under that pose exceeds this is left out
};

struct TagFit {
  int id = 0;
  int sightings = 0;
  double rms_px = 0.0;  // under the final pose, over its corners in every sighting
  bool used = false;    // false: left out as disagreeing
};

struct PoseCalibration {
  CameraPose pose;
  double rms_px = 0.0;  // over the corners used
  int corners_used = 0;
  std::vector<TagFit> tags;         // the known tags seen, by id
  std::vector<int> unknown_ids;     // seen but not in the room's tags (ignored)
  glm::dvec3 position_sigma{0.0};   // 1σ of the camera position, scene axes (m)
  double rotation_sigma_deg = 0.0;  // 1σ of the camera's rotation angle (RMS over the axes)
};

// k: the intrinsics at the frames' size. Throws std::runtime_error when no sighting is of a
// known tag (naming the ids seen and the ids known), or when fewer than two known tags agree.
PoseCalibration calibrate_pose(const CameraIntrinsics& k, const RoomTags& room,
                               std::span<const TagSighting> sightings,
                               const PoseCalibrationOptions& options = {});

// The tags in up to max_frames frames of a source (detector options as a tracking config's:
// family from the room's tags, decimation 1, the decision-margin gate), and the frames' size.
struct TagCollection {
  std::vector<TagSighting> sightings;
  int width = 0, height = 0;
  std::int64_t frames = 0;
};
TagCollection collect_tag_sightings(capture::FrameSource& source, const std::string& family,
                                    const DetectorConfig& detector, std::int64_t max_frames);

}  // namespace tilf::tracking
