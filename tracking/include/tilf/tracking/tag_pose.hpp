#pragma once
// Tag pose from its four corners. A planar square seen nearly fronto-parallel has two poses
// that reproject almost equally well (the tag tilted towards or away from the camera): both
// are returned, and a PoseTrack picks between them by reprojection error accumulated over time
// and by temporal consistency with the marker's tracked rotation.
#include <tilf/tracking/camera_model.hpp>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include <array>
#include <optional>
#include <vector>

namespace tilf::tracking {

// Camera-from-tag transform in AprilTag's frames (tag: x right, y down, z into the tag; the
// camera as in camera_model.hpp).
struct TagPose {
  glm::dmat3 rotation{1.0};
  glm::dvec3 translation{0.0};
  double reprojection_error = 0.0;  // RMS over the corners, pixels

  glm::dvec3 to_camera(const glm::dvec3& p_tag) const { return rotation * p_tag + translation; }
};

// Both solutions of the planar problem (IPPE, OpenCV's SOLVEPNP_IPPE_SQUARE, with the
// camera's distortion), best first. corners are AprilTag's, in its order; size is the edge
// of the black square. Empty when the corners are degenerate.
std::vector<TagPose> estimate_tag_poses(const std::array<glm::dvec2, 4>& corners,
                                        const CameraIntrinsics& k, double size);

// libapriltag's estimate_tag_pose (homography, then orthogonal iteration; it keeps the better
// of its two minima) on undistorted corners: a cross-check of estimate_tag_poses. Debian's
// libapriltag exports only this entry point, not estimate_tag_pose_orthogonal_iteration.
std::optional<TagPose> estimate_tag_pose_apriltag(const std::array<glm::dvec2, 4>& corners,
                                                  const CameraIntrinsics& k, double size);

struct PoseChoice {
  std::size_t index = 0;   // into the candidates
  bool ambiguous = false;  // errors too close to tell the solutions apart in this frame
  bool switched = false;   // the track moved to the other solution in this frame
};

// Angle (radians) of the rotation between a and b.
double rotation_angle(const glm::dmat3& a, const glm::dmat3& b);

// One marker's pose over time. Each frame's candidates are matched to the tracked rotation:
// the nearer one continues the track, the other is the flip. Each frame adds its evidence
// (same² - other² squared reprojection errors, px², minus a small drift) to a one-sided
// cumulative sum (CUSUM); the track flips when the sum exceeds switch_evidence. A clearly
// better other solution (a wrong first pick at a large tilt) wins in one frame, a single noisy
// frame never flips a still marker, and a consistently better one wins within a few frames.
// "ambiguous" (errors within ambiguity_ratio and ambiguity_px of each other) is reported.
class PoseTrack {
 public:
  PoseTrack(double ambiguity_ratio, double ambiguity_px, double switch_evidence = 0.5)
      : ratio_(ambiguity_ratio), px_(ambiguity_px), switch_evidence_(switch_evidence) {}

  PoseChoice choose(const std::vector<TagPose>& candidates);
  const std::optional<glm::dmat3>& rotation() const { return rotation_; }
  void reset() { *this = PoseTrack(ratio_, px_, switch_evidence_); }

 private:
  double ratio_, px_, switch_evidence_;
  std::optional<glm::dmat3> rotation_;
  double evidence_ = 0.0;
};

}  // namespace tilf::tracking
