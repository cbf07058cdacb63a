#pragma once
// The equirectangular (lat-long) mapping of DESIGN.md §3, stated once here:
//   column u in [0,1) -> azimuth  phi   = 2 pi u, from -Z towards +X around +Y,
//   row    v in [0,1] -> polar    theta = pi v,   from +Y,
//   direction = (sin theta sin phi, cos theta, -sin theta cos phi).
// Pixel (x, y) of a W x H image has its centre at u = (x + 0.5) / W, v = (y + 0.5) / H.
#include <tilf/render/math.hpp>

#include <algorithm>

namespace tilf {

inline Vec3 latlong_direction(const Vec2& uv) {
  const float phi = 2.0f * kPi * uv.x;
  const float theta = kPi * uv.y;
  const float st = std::sin(theta);
  return {st * std::sin(phi), std::cos(theta), -st * std::cos(phi)};
}

// Inverse of latlong_direction for a unit vector; u in [0,1), v in [0,1].
inline Vec2 latlong_uv(const Vec3& d) {
  const float theta = std::acos(std::clamp(d.y, -1.0f, 1.0f));
  float phi = std::atan2(d.x, -d.z);
  if (phi < 0.0f) phi += 2.0f * kPi;
  float u = phi / (2.0f * kPi);
  if (u >= 1.0f) u = 0.0f;
  return {u, theta / kPi};
}

// Solid angle of pixel row y in a W x H lat-long image: (2 pi / W) (cos theta0 - cos theta1).
inline float latlong_pixel_solid_angle(int y, int width, int height) {
  const float t0 = kPi * static_cast<float>(y) / height;
  const float t1 = kPi * static_cast<float>(y + 1) / height;
  return (2.0f * kPi / width) * (std::cos(t0) - std::cos(t1));
}

}  // namespace tilf
