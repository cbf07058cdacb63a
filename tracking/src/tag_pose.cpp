#include <tilf/tracking/tag_pose.hpp>

#include "opencv_camera.hpp"

#include <apriltag/apriltag.h>
#include <apriltag/apriltag_pose.h>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <glm/matrix.hpp>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <memory>

namespace tilf::tracking {
namespace {

// The tag's corners in its own frame, in AprilTag's corner order (which is also the order
// SOLVEPNP_IPPE_SQUARE requires).
std::vector<cv::Point3d> object_corners(double size) {
  const double h = 0.5 * size;
  return {{-h, h, 0.0}, {h, h, 0.0}, {h, -h, 0.0}, {-h, -h, 0.0}};
}

using detail::camera_matrix;
using detail::to_glm;

double rms_reprojection(const TagPose& pose, const std::array<glm::dvec2, 4>& corners,
                        const CameraIntrinsics& k, double size) {
  const auto obj = object_corners(size);
  double sum = 0.0;
  for (int i = 0; i < 4; ++i) {
    const glm::dvec3 p = pose.to_camera({obj[i].x, obj[i].y, obj[i].z});
    if (p.z <= 0.0) return INFINITY;
    const glm::dvec2 d = project(k, p) - corners[i];
    sum += glm::dot(d, d);
  }
  return std::sqrt(sum / 4.0);
}

struct FreeDeleter {
  void operator()(void* p) const { std::free(p); }
};
using MatdPtr = std::unique_ptr<matd_t, FreeDeleter>;

// A matd_t is one calloc'd block (header + data) and Debian's libapriltag exports no matd_*
// function, so allocation and release are ours.
MatdPtr make_matd(unsigned rows, unsigned cols) {
  void* block = std::calloc(1, sizeof(matd_t) + sizeof(double) * rows * cols);
  if (block == nullptr) throw std::bad_alloc();
  MatdPtr m(static_cast<matd_t*>(block));
  m->nrows = rows;
  m->ncols = cols;
  return m;
}

}  // namespace

std::vector<TagPose> estimate_tag_poses(const std::array<glm::dvec2, 4>& corners,
                                        const CameraIntrinsics& k, double size) {
  std::vector<cv::Point2d> image;
  for (const auto& c : corners)
    image.emplace_back(c.x, c.y);
  std::vector<cv::Mat> rvecs, tvecs;
  const cv::Mat dist(1, 5, CV_64F, const_cast<double*>(k.distortion.data()));
  try {
    cv::solvePnPGeneric(object_corners(size), image, camera_matrix(k), dist, rvecs, tvecs, false,
                        cv::SOLVEPNP_IPPE_SQUARE);
  } catch (const cv::Exception&) {
    return {};  // degenerate corners
  }
  std::vector<TagPose> out;
  for (std::size_t i = 0; i < rvecs.size(); ++i) {
    cv::Mat r;
    cv::Rodrigues(rvecs[i], r);
    TagPose pose;
    pose.rotation = to_glm(r);
    pose.translation = {tvecs[i].at<double>(0), tvecs[i].at<double>(1), tvecs[i].at<double>(2)};
    pose.reprojection_error = rms_reprojection(pose, corners, k, size);
    if (pose.translation.z > 0.0 && std::isfinite(pose.reprojection_error)) out.push_back(pose);
  }
  std::sort(out.begin(), out.end(), [](const TagPose& a, const TagPose& b) {
    return a.reprojection_error < b.reprojection_error;
  });
  return out;
}

std::optional<TagPose> estimate_tag_pose_apriltag(const std::array<glm::dvec2, 4>& corners,
                                                  const CameraIntrinsics& k, double size) {
  apriltag_detection_t det{};
  std::vector<cv::Point2f> ideal = {{-1.0f, 1.0f}, {1.0f, 1.0f}, {1.0f, -1.0f}, {-1.0f, -1.0f}};
  std::vector<cv::Point2f> image;
  glm::dvec2 centre{0.0};
  for (int i = 0; i < 4; ++i) {
    const glm::dvec2 u = undistort_pixel(k, corners[i]);
    det.p[i][0] = u.x;
    det.p[i][1] = u.y;
    image.emplace_back(static_cast<float>(u.x), static_cast<float>(u.y));
    centre += 0.25 * u;
  }
  det.c[0] = centre.x;
  det.c[1] = centre.y;
  // AprilTag's H maps the ideal tag (corners at ±1) to pixels, as its detector sets it.
  const cv::Mat h = cv::getPerspectiveTransform(ideal, image);
  if (h.empty()) return std::nullopt;
  const MatdPtr hm = make_matd(3, 3);
  for (int i = 0; i < 9; ++i)
    hm->data[i] = h.at<double>(i / 3, i % 3);
  det.H = hm.get();
  apriltag_detection_info_t info{&det, size, k.fx, k.fy, k.cx, k.cy};
  apriltag_pose_t raw{nullptr, nullptr};
  estimate_tag_pose(&info, &raw);
  const MatdPtr r(raw.R), t(raw.t);
  if (r == nullptr || t == nullptr) return std::nullopt;
  TagPose pose;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      pose.rotation[j][i] = r->data[i * 3 + j];
    pose.translation[i] = t->data[i];
  }
  CameraIntrinsics ideal_k = k;
  ideal_k.distortion = {};
  std::array<glm::dvec2, 4> undistorted;
  for (int i = 0; i < 4; ++i)
    undistorted[i] = {det.p[i][0], det.p[i][1]};
  pose.reprojection_error = rms_reprojection(pose, undistorted, ideal_k, size);
  return pose;
}

double rotation_angle(const glm::dmat3& a, const glm::dmat3& b) {
  const glm::dmat3 d = glm::transpose(a) * b;
  const double c = std::clamp((d[0][0] + d[1][1] + d[2][2] - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c);
}

PoseChoice PoseTrack::choose(const std::vector<TagPose>& candidates) {
  PoseChoice choice;
  if (candidates.empty()) return choice;
  if (candidates.size() == 1 || !rotation_) {
    rotation_ = candidates[0].rotation;
    choice.ambiguous = candidates.size() > 1 && candidates[1].reprojection_error <
                                                    ratio_ * candidates[0].reprojection_error + px_;
    return choice;
  }
  const double a0 = rotation_angle(*rotation_, candidates[0].rotation);
  const double a1 = rotation_angle(*rotation_, candidates[1].rotation);
  const std::size_t same = a1 < a0 ? 1 : 0, other = 1 - same;
  const double es = candidates[same].reprojection_error;
  const double eo = candidates[other].reprojection_error;
  choice.ambiguous = eo < ratio_ * es + px_ && es < ratio_ * eo + px_;
  // The drift keeps equal fits (a fronto-parallel tag) from random-walking into a flip.
  const double drift = 0.2 * switch_evidence_;
  evidence_ = std::max(0.0, evidence_ + es * es - eo * eo - drift);
  std::size_t pick = same;
  if (evidence_ > switch_evidence_) {
    pick = other;
    evidence_ = 0.0;
    choice.switched = true;
  }
  choice.index = pick;
  rotation_ = candidates[pick].rotation;
  return choice;
}

}  // namespace tilf::tracking
