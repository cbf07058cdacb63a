#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/pose_calibration.hpp>
#include <tilf/tracking/tag_detector.hpp>

#include "opencv_camera.hpp"

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include <algorithm>
#include <cmath>
#include <map>
#include <set>
#include <stdexcept>

namespace tilf::tracking {
namespace {

struct Correspondences {
  std::vector<cv::Point3d> world;
  std::vector<cv::Point2d> image;
  std::vector<int> tag;  // each corner's tag id
};

using detail::camera_matrix;

cv::Mat dist_of(const CameraIntrinsics& k) {
  return detail::distortion_of(k);
}

CameraPose pose_from(const cv::Vec3d& rvec, const cv::Vec3d& tvec) {
  cv::Mat r;
  cv::Rodrigues(rvec, r);  // camera_from_world
  CameraPose pose;
  const glm::dmat3 m = glm::transpose(detail::to_glm(r));
  pose.world_from_camera = m;
  pose.position = -(m * glm::dvec3(tvec[0], tvec[1], tvec[2]));
  return pose;
}

// Squared reprojection error of each corner under a pose.
std::vector<double> squared_errors(const CameraIntrinsics& k, const CameraPose& pose,
                                   const Correspondences& c) {
  std::vector<double> out;
  for (std::size_t i = 0; i < c.world.size(); ++i) {
    const glm::dvec3 p = pose.to_camera({c.world[i].x, c.world[i].y, c.world[i].z});
    const glm::dvec2 d =
        p.z > 0.0 ? project(k, p) - glm::dvec2(c.image[i].x, c.image[i].y) : glm::dvec2(1e6);
    out.push_back(glm::dot(d, d));
  }
  return out;
}

// Per tag: sightings (corners / 4) and RMS under errors.
std::map<int, std::pair<int, double>> per_tag(const Correspondences& c,
                                              const std::vector<double>& sq) {
  std::map<int, std::pair<int, double>> out;
  for (std::size_t i = 0; i < sq.size(); ++i) {
    auto& [n, sum] = out[c.tag[i]];
    ++n;
    sum += sq[i];
  }
  for (auto& [id, v] : out)
    v = {v.first / 4, std::sqrt(v.second / v.first)};
  return out;
}

Correspondences only_tags(const Correspondences& c, const std::set<int>& keep) {
  Correspondences out;
  for (std::size_t i = 0; i < c.world.size(); ++i) {
    if (!keep.contains(c.tag[i])) continue;
    out.world.push_back(c.world[i]);
    out.image.push_back(c.image[i]);
    out.tag.push_back(c.tag[i]);
  }
  return out;
}

// The pose perturbed: the camera moved by dp (scene axes) and turned by dw (a rotation
// vector in scene axes).
CameraPose perturbed(const CameraPose& p, const glm::dvec3& dp, const glm::dvec3& dw) {
  CameraPose out = p;
  out.position += dp;
  cv::Mat r;
  cv::Rodrigues(cv::Vec3d(dw.x, dw.y, dw.z), r);
  out.world_from_camera = detail::to_glm(r) * p.world_from_camera;
  return out;
}

// Covariance of (position, rotation vector) from a central-difference Jacobian of the
// residuals; σ² from the residuals themselves (2N - 6 degrees of freedom).
cv::Matx66d pose_covariance(const CameraIntrinsics& k, const CameraPose& pose,
                            const Correspondences& c, double sum_sq) {
  const std::size_t n = c.world.size();
  cv::Mat j(static_cast<int>(2 * n), 6, CV_64F);
  const double h[2] = {1e-6, 1e-7};  // m, rad
  for (int q = 0; q < 6; ++q) {
    glm::dvec3 dp(0.0), dw(0.0);
    (q < 3 ? dp : dw)[q % 3] = h[q / 3];
    const CameraPose plus = perturbed(pose, dp, dw), minus = perturbed(pose, -dp, -dw);
    for (std::size_t i = 0; i < n; ++i) {
      const glm::dvec3 w(c.world[i].x, c.world[i].y, c.world[i].z);
      const glm::dvec2 d =
          (project(k, plus.to_camera(w)) - project(k, minus.to_camera(w))) / (2.0 * h[q / 3]);
      j.at<double>(static_cast<int>(2 * i), q) = d.x;
      j.at<double>(static_cast<int>(2 * i + 1), q) = d.y;
    }
  }
  const double sigma2 = sum_sq / std::max(1.0, 2.0 * static_cast<double>(n) - 6.0);
  const cv::Mat jtj = j.t() * j;
  return cv::Matx66d(cv::Mat(jtj.inv(cv::DECOMP_SVD) * sigma2));
}

Correspondences known_corners(const RoomTags& room, std::span<const TagSighting> sightings,
                              std::set<int>& unknown) {
  Correspondences c;
  for (const TagSighting& s : sightings) {
    const RoomTag* t = room.find(s.id);
    if (t == nullptr) {
      unknown.insert(s.id);
      continue;
    }
    const auto corners = t->corners();
    for (int i = 0; i < 4; ++i) {
      c.world.emplace_back(corners[i].x, corners[i].y, corners[i].z);
      c.image.emplace_back(s.corners[i].x, s.corners[i].y);
      c.tag.push_back(s.id);
    }
  }
  return c;
}

std::string id_list(const std::set<int>& ids) {
  std::string out;
  for (int id : ids)
    out += (out.empty() ? "" : ", ") + std::to_string(id);
  return out.empty() ? "none" : out;
}

void require_known(const Correspondences& c, const RoomTags& room, std::span<const TagSighting> s,
                   const std::set<int>& unknown) {
  if (s.empty()) throw std::runtime_error("no AprilTag (" + room.family + ") in any frame");
  if (!c.world.empty()) return;
  std::set<int> known;
  for (const RoomTag& t : room.tags)
    known.insert(t.id);
  throw std::runtime_error("none of the tags seen (ids " + id_list(unknown) +
                           ") is in the room's tags (ids " + id_list(known) + ")");
}

// RANSAC over the corners, then the tags that agree with it.
std::set<int> agreeing_tags(const CameraIntrinsics& k, const Correspondences& c,
                            const PoseCalibrationOptions& o) {
  cv::Vec3d rvec, tvec;
  std::vector<int> inliers;
  const bool ok =
      cv::solvePnPRansac(c.world, c.image, camera_matrix(k), dist_of(k), rvec, tvec, false, 500,
                         static_cast<float>(o.ransac_px), 0.999, inliers, cv::SOLVEPNP_SQPNP);
  if (!ok) throw std::runtime_error("no camera pose fits the tags' corners");
  std::set<int> agree;
  for (const auto& [id, fit] : per_tag(c, squared_errors(k, pose_from(rvec, tvec), c))) {
    if (fit.second <= o.tag_px) agree.insert(id);
  }
  return agree;
}

}  // namespace

PoseCalibration calibrate_pose(const CameraIntrinsics& k, const RoomTags& room,
                               std::span<const TagSighting> sightings,
                               const PoseCalibrationOptions& o) {
  std::set<int> unknown;
  const Correspondences all = known_corners(room, sightings, unknown);
  require_known(all, room, sightings, unknown);
  const std::set<int> agree = agreeing_tags(k, all, o);
  if (agree.size() < 2) {
    throw std::runtime_error("fewer than two of the room's tags agree on a camera pose (" +
                             std::to_string(agree.size()) + " of " +
                             std::to_string(all.world.size() / 4) +
                             " sightings); check their places in the room's tags");
  }
  const Correspondences used = only_tags(all, agree);
  cv::Vec3d rvec, tvec;
  cv::solvePnP(used.world, used.image, camera_matrix(k), dist_of(k), rvec, tvec, false,
               cv::SOLVEPNP_SQPNP);
  cv::solvePnPRefineLM(used.world, used.image, camera_matrix(k), dist_of(k), rvec, tvec);
  PoseCalibration out;
  out.pose = pose_from(rvec, tvec);
  const std::vector<double> sq_used = squared_errors(k, out.pose, used);
  double sum = 0.0;
  for (double e : sq_used)
    sum += e;
  out.corners_used = static_cast<int>(sq_used.size());
  out.rms_px = std::sqrt(sum / static_cast<double>(sq_used.size()));
  for (const auto& [id, fit] : per_tag(all, squared_errors(k, out.pose, all)))
    out.tags.push_back({id, fit.first, fit.second, agree.contains(id)});
  out.unknown_ids.assign(unknown.begin(), unknown.end());
  const cv::Matx66d cov = pose_covariance(k, out.pose, used, sum);
  out.position_sigma = {std::sqrt(cov(0, 0)), std::sqrt(cov(1, 1)), std::sqrt(cov(2, 2))};
  out.rotation_sigma_deg = glm::degrees(std::sqrt((cov(3, 3) + cov(4, 4) + cov(5, 5)) / 3.0));
  return out;
}

TagCollection collect_tag_sightings(capture::FrameSource& source, const std::string& family,
                                    const DetectorConfig& d, std::int64_t max_frames) {
  TagDetectorOptions o = detector_options(d);
  o.family = family;
  const TagDetector detector(o);
  TagCollection c;
  std::vector<std::uint8_t> gray;
  while (max_frames == 0 || c.frames < max_frames) {
    const std::optional<capture::Frame> frame = source.next();
    if (!frame) break;
    if (c.frames == 0) {
      c.width = frame->width;
      c.height = frame->height;
    } else if (frame->width != c.width || frame->height != c.height) {
      throw std::runtime_error(source.info().uri + ": frames change size");
    }
    for (const TagDetection& det : detector.detect(gray_view(*frame, gray))) {
      if (det.decision_margin >= d.min_decision_margin)
        c.sightings.push_back({c.frames, det.id, pose_corners(det)});
    }
    ++c.frames;
  }
  if (c.frames == 0) throw std::runtime_error(source.info().uri + ": no frames");
  return c;
}

}  // namespace tilf::tracking
