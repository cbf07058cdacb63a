#include <tilf/tracking/light_offsets.hpp>
#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/tag_detector.hpp>
#include <tilf/tracking/tag_pose.hpp>

#include <opencv2/core.hpp>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include <array>
#include <cmath>
#include <stdexcept>

#include "opencv_camera.hpp"

namespace tilf::tracking {
namespace {

// One of a marker's two pose solutions followed over the frames: sums for the mean pose.
struct SolutionTrack {
  glm::dmat3 rotation_sum{0.0};
  glm::dvec3 translation_sum{0.0};
  double squared_error = 0.0;
  int frames = 0;
  std::optional<glm::dmat3> last;

  void add(const TagPose& p) {
    rotation_sum += p.rotation;
    translation_sum += p.translation;
    squared_error += p.reprojection_error * p.reprojection_error;
    ++frames;
    last = p.rotation;
  }
};

// The rotation nearest a sum of rotations (SVD: U Vᵀ).
glm::dmat3 nearest_rotation(const glm::dmat3& m) {
  cv::Mat a(3, 3, CV_64F);
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      a.at<double>(i, j) = m[j][i];
  }
  const cv::SVD svd(a);
  cv::Mat r = svd.u * svd.vt;
  if (cv::determinant(r) < 0.0) r = -r;
  return detail::to_glm(r);
}

// Both solutions of every frame that sees the marker, matched to the tracks by rotation.
std::array<SolutionTrack, 2> follow_marker(const TrackingConfig& config, const MarkerConfig& m,
                                           std::span<const capture::Frame> frames,
                                           const TagDetector& detector) {
  std::array<SolutionTrack, 2> tracks;
  std::vector<std::uint8_t> gray;
  for (const capture::Frame& f : frames) {
    const GrayView view = gray_view(f, gray);
    const CameraIntrinsics k = config.camera.intrinsics.scaled_to(view.width, view.height);
    for (const TagDetection& det : detector.detect(view)) {
      if (det.id != m.id || det.decision_margin < config.detector.min_decision_margin) continue;
      const std::vector<TagPose> poses = estimate_tag_poses(pose_corners(det), k, m.size);
      if (poses.size() != 2) break;
      const bool swap = tracks[0].last && rotation_angle(poses[1].rotation, *tracks[0].last) <
                                              rotation_angle(poses[0].rotation, *tracks[0].last);
      tracks[0].add(poses[swap ? 1 : 0]);
      tracks[1].add(poses[swap ? 0 : 1]);
      break;
    }
  }
  return tracks;
}

}  // namespace

std::vector<MeasuredOffset> measure_light_offsets(const TrackingConfig& config,
                                                  std::span<const capture::Frame> frames,
                                                  std::span<const Light> lights) {
  TagDetectorOptions o = detector_options(config.detector);
  o.quad_decimate = 1.0f;  // calibration is not in a hurry
  const TagDetector detector(o);
  const CameraPose& cam = config.camera.pose;
  std::vector<MeasuredOffset> out;
  for (const MarkerConfig& m : config.markers) {
    const Light* light = nullptr;
    for (const Light& l : lights) {
      if (l.id == m.light) light = &l;
    }
    if (light == nullptr)
      throw std::runtime_error("marker " + std::to_string(m.id) + ": light '" + m.light +
                               "' is not in the scene");
    const auto tracks = follow_marker(config, m, frames, detector);
    if (tracks[0].frames == 0)
      throw std::runtime_error("marker " + std::to_string(m.id) + " (light '" + m.light +
                               "') is in none of the " + std::to_string(frames.size()) +
                               " frames (or below the decision-margin gate)");
    const int best = tracks[0].squared_error <= tracks[1].squared_error ? 0 : 1;
    const SolutionTrack& t = tracks[static_cast<std::size_t>(best)];
    const double n = t.frames;
    const glm::dmat3 world_from_tag = cam.world_from_camera * nearest_rotation(t.rotation_sum);
    const glm::dvec3 tag_position = cam.to_world(t.translation_sum / n);
    const glm::dmat3 tag_from_world = glm::transpose(world_from_tag);
    MeasuredOffset r;
    r.id = m.id;
    r.light = m.light;
    r.light_offset = Vec3(tag_from_world * (glm::dvec3(light->position) - tag_position));
    r.light_direction = Vec3(glm::normalize(tag_from_world * glm::dvec3(light->direction)));
    r.frames = t.frames;
    r.rms_px = std::sqrt(t.squared_error / n);
    const double other = std::sqrt(tracks[static_cast<std::size_t>(1 - best)].squared_error / n);
    r.ambiguity = r.rms_px > 0.0 ? other / r.rms_px : INFINITY;
    out.push_back(r);
  }
  return out;
}

}  // namespace tilf::tracking
