#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/tag_detector.hpp>
#include <tilf/tracking/tag_locator.hpp>
#include <tilf/tracking/tag_pose.hpp>

#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace tilf::tracking {

TagLocation locate_tag(const TrackingConfig& config, std::span<const capture::Frame> frames, int id,
                       double size, const Vec3& offset) {
  if (frames.empty()) throw std::invalid_argument("tag " + std::to_string(id) + ": no frames");
  if (!std::isfinite(size)) throw std::invalid_argument("tag size must be finite");
  if (!(size > 0.0)) {
    const MarkerConfig* m = config.find_marker(id);
    size = m != nullptr ? m->size : config.marker_size;
  }
  const TagDetector detector(detector_options(config.detector));
  const CameraPose& cam = config.camera.pose;
  std::vector<glm::dvec3> seen;
  double distance = 0.0, reprojection = 0.0;
  std::vector<std::uint8_t> gray;
  for (const capture::Frame& f : frames) {
    const GrayView view = gray_view(f, gray);
    const CameraIntrinsics k = config.camera.intrinsics.scaled_to(view.width, view.height);
    for (const TagDetection& det : detector.detect(view)) {
      if (det.id != id || det.decision_margin < config.detector.min_decision_margin) continue;
      const std::vector<TagPose> poses = estimate_tag_poses(pose_corners(det), k, size);
      if (poses.empty()) continue;
      const TagPose& p = poses.front();  // the better reprojection; the centre is shared
      seen.push_back(cam.to_world(p.to_camera(glm::dvec3(offset))));
      distance += glm::length(p.translation);
      reprojection += p.reprojection_error;
      break;  // one sighting per frame
    }
  }
  if (seen.empty())
    throw std::runtime_error("tag " + std::to_string(id) + " (" + config.detector.family +
                             ") is in none of the tracker's " + std::to_string(frames.size()) +
                             " frames (or below the decision-margin gate of " +
                             std::to_string(config.detector.min_decision_margin) + ")");
  glm::dvec3 mean(0.0);
  for (const glm::dvec3& q : seen)
    mean += q;
  const double n = static_cast<double>(seen.size());
  mean /= n;
  double sq = 0.0;
  for (const glm::dvec3& q : seen)
    sq += glm::dot(q - mean, q - mean);
  return {Vec3(mean), static_cast<int>(seen.size()), std::sqrt(sq / n), distance / n,
          reprojection / n};
}

}  // namespace tilf::tracking
