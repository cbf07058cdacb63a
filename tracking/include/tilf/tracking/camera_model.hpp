#pragma once
// The tracker camera: pinhole intrinsics with OpenCV's Brown–Conrady distortion
// (k1, k2, p1, p2, k3) and its pose in the scene frame. Pixel coordinates follow OpenCV and
// AprilTag: the centre of pixel (i, j) is at (i, j), so a W-wide image has cx = (W - 1) / 2
// when the optical axis passes through its middle. Camera axes follow OpenCV too: x right,
// y down, z forward (the scene frame is +Y up, DESIGN.md §3).
#include <tilf/render/camera.hpp>
#include <tilf/render/math.hpp>

#include <glm/mat3x3.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <array>

namespace tilf::tracking {

struct CameraIntrinsics {
  int width = 0;
  int height = 0;
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  std::array<double, 5> distortion{};  // k1, k2, p1, p2, k3

  // The same camera delivering width × height frames (binned or scaled sensor readout).
  CameraIntrinsics scaled_to(int new_width, int new_height) const;
  bool has_distortion() const;
};

// Distorted pixel of a point in camera coordinates (z > 0).
glm::dvec2 project(const CameraIntrinsics& k, const glm::dvec3& p_camera);
// Ideal (undistorted) pixel for a measured pixel; inverts the distortion iteratively.
glm::dvec2 undistort_pixel(const CameraIntrinsics& k, const glm::dvec2& pixel);

struct CameraPose {
  glm::dvec3 position{0.0};
  // Columns: the camera's x (right), y (down) and z (forward) axes in the scene frame.
  glm::dmat3 world_from_camera{1.0};

  static CameraPose look_at(const Vec3& eye, const Vec3& target, const Vec3& up);
  glm::dvec3 to_world(const glm::dvec3& p_camera) const;
  glm::dvec3 to_camera(const glm::dvec3& p_world) const;
};

// Intrinsics of a render camera (render/camera.hpp: pinhole, vertical field of view) at
// width × height, so synthetic footage and its tracking config agree exactly.
CameraIntrinsics intrinsics_from_fov(float fov_y, int width, int height);
// The pose of a render camera in the tracker's axes (its right, -up, -backward).
CameraPose pose_of(const Camera& camera);

}  // namespace tilf::tracking
