#include <tilf/tracking/camera_model.hpp>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include <cmath>
#include <stdexcept>

namespace tilf::tracking {

CameraIntrinsics CameraIntrinsics::scaled_to(int new_width, int new_height) const {
  if (new_width == width && new_height == height) return *this;
  const double sx = static_cast<double>(new_width) / width;
  const double sy = static_cast<double>(new_height) / height;
  if (std::abs(sx - sy) > 1e-3 * sx) {
    throw std::invalid_argument("frames of " + std::to_string(new_width) + "x" +
                                std::to_string(new_height) + " do not match the calibrated " +
                                std::to_string(width) + "x" + std::to_string(height) +
                                " aspect ratio");
  }
  CameraIntrinsics k = *this;
  k.width = new_width;
  k.height = new_height;
  k.fx *= sx;
  k.fy *= sy;
  // Pixel centres sit at integers, so the image edge is at -0.5 and scales about it.
  k.cx = (cx + 0.5) * sx - 0.5;
  k.cy = (cy + 0.5) * sy - 0.5;
  return k;
}

bool CameraIntrinsics::has_distortion() const {
  for (double d : distortion) {
    if (d != 0.0) return true;
  }
  return false;
}

namespace {

glm::dvec2 distort_normalised(const std::array<double, 5>& d, const glm::dvec2& n) {
  const double r2 = n.x * n.x + n.y * n.y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  return {n.x * radial + 2.0 * d[2] * n.x * n.y + d[3] * (r2 + 2.0 * n.x * n.x),
          n.y * radial + d[2] * (r2 + 2.0 * n.y * n.y) + 2.0 * d[3] * n.x * n.y};
}

}  // namespace

glm::dvec2 project(const CameraIntrinsics& k, const glm::dvec3& p) {
  const glm::dvec2 n = distort_normalised(k.distortion, {p.x / p.z, p.y / p.z});
  return {k.fx * n.x + k.cx, k.fy * n.y + k.cy};
}

glm::dvec2 undistort_pixel(const CameraIntrinsics& k, const glm::dvec2& pixel) {
  if (!k.has_distortion()) return pixel;
  const glm::dvec2 target{(pixel.x - k.cx) / k.fx, (pixel.y - k.cy) / k.fy};
  // Fixed-point iteration (as OpenCV's undistortPoints): converges for the mild distortion
  // of tracking lenses in a few steps.
  glm::dvec2 n = target;
  for (int i = 0; i < 20; ++i) {
    const glm::dvec2 err = distort_normalised(k.distortion, n) - target;
    n -= err;
    if (glm::dot(err, err) < 1e-24) break;
  }
  return {k.fx * n.x + k.cx, k.fy * n.y + k.cy};
}

CameraPose CameraPose::look_at(const Vec3& eye, const Vec3& target, const Vec3& up) {
  const glm::dvec3 forward = glm::normalize(glm::dvec3(target) - glm::dvec3(eye));
  const glm::dvec3 right = glm::normalize(glm::cross(forward, glm::dvec3(up)));
  if (!std::isfinite(right.x) || !std::isfinite(forward.x)) {
    throw std::invalid_argument("camera: position, look_at and up must span a frame");
  }
  const glm::dvec3 down = glm::cross(forward, right);
  CameraPose pose;
  pose.position = glm::dvec3(eye);
  pose.world_from_camera = glm::dmat3(right, down, forward);
  return pose;
}

glm::dvec3 CameraPose::to_world(const glm::dvec3& p) const {
  return world_from_camera * p + position;
}

glm::dvec3 CameraPose::to_camera(const glm::dvec3& p) const {
  return glm::transpose(world_from_camera) * (p - position);
}

CameraIntrinsics intrinsics_from_fov(float fov_y, int width, int height) {
  CameraIntrinsics k;
  k.width = width;
  k.height = height;
  k.fy = 0.5 * height / std::tan(0.5 * static_cast<double>(fov_y));
  k.fx = k.fy;  // render cameras have square pixels
  k.cx = 0.5 * width - 0.5;
  k.cy = 0.5 * height - 0.5;
  return k;
}

CameraPose pose_of(const Camera& camera) {
  CameraPose pose;
  pose.position = glm::dvec3(camera.position);
  const glm::dmat3 o(camera.orientation);
  pose.world_from_camera = glm::dmat3(o[0], -o[1], -o[2]);
  return pose;
}

}  // namespace tilf::tracking
