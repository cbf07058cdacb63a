#include <tilf/capture/probe_mapping.hpp>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <stdexcept>

namespace tilf::capture {

ViewFrame ViewFrame::from(const Vec3& view_dir, const Vec3& up, const std::string& option) {
  const Vec3 f = glm::normalize(view_dir);
  const Vec3 r = glm::normalize(glm::cross(f, up));
  if (!is_finite(f) || !is_finite(r) || glm::length(glm::cross(f, glm::normalize(up))) < 1e-3f)
    throw std::invalid_argument(option +
                                ": the view direction and up must be non-zero and not parallel");
  return {f, r, glm::cross(r, f)};
}

Vec3 mirror_ball_direction(const ViewFrame& v, const Vec2& q) {
  const float z = std::sqrt(std::max(0.0f, 1.0f - glm::dot(q, q)));
  const Vec3 n = q.x * v.right - q.y * v.up - z * v.forward;
  return glm::normalize(v.forward - 2.0f * glm::dot(v.forward, n) * n);
}

std::optional<Vec2> mirror_ball_point(const ViewFrame& v, const Vec3& d) {
  // The normal halves the angle between the reflected direction and the way back to the camera.
  const Vec3 h = d - v.forward;
  const float len = glm::length(h);
  if (len < 1e-6f) return std::nullopt;
  const Vec3 n = h / len;
  return Vec2(glm::dot(n, v.right), -glm::dot(n, v.up));
}

double mirror_ball_resolved_deg(double ball_radius_px, int probe_width) {
  const double c =
      2.0 * probe_width / (std::numbers::pi * ball_radius_px);  // cos(theta / 2) at the limit
  if (!(c < 1.0)) return 0.0;
  return 2.0 * std::acos(c) * 180.0 / std::numbers::pi;
}

double mirror_ball_radius_needed(double field_deg, int probe_width) {
  return 2.0 * probe_width /
         (std::numbers::pi * std::cos(0.5 * field_deg * std::numbers::pi / 180.0));
}

Vec3 mirror_ball_direction(const ViewFrame& v, const Vec2& q, float distance) {
  const float tan_alpha = std::tan(std::asin(1.0f / distance));
  const Vec3 ray = glm::normalize(v.forward + tan_alpha * (q.x * v.right - q.y * v.up));
  // Unit ball at the origin, camera at -distance forward.
  const Vec3 eye = -distance * v.forward;
  const float b = glm::dot(eye, ray);
  const float disc = std::max(0.0f, b * b - (distance * distance - 1.0f));
  const Vec3 n = glm::normalize(eye + (-b - std::sqrt(disc)) * ray);
  return glm::normalize(ray - 2.0f * glm::dot(ray, n) * n);
}

std::optional<Vec2> mirror_ball_point(const ViewFrame& v, const Vec3& d, float distance) {
  const std::optional<Vec2> target = mirror_ball_point(v, d);
  if (!target) return std::nullopt;
  Vec2 q = *target;
  for (int step = 0; step < 8; ++step) {
    const std::optional<Vec2> seen = mirror_ball_point(v, mirror_ball_direction(v, q, distance));
    if (!seen) return std::nullopt;
    const Vec2 correction = *target - *seen;
    q += correction;
    if (glm::dot(q, q) > 1.0f) q /= glm::length(q);
    if (glm::length(correction) < 1e-5f) break;
  }
  return q;
}

Vec3 fisheye_direction(const ViewFrame& v, const Vec2& q, float fov) {
  const float rho = glm::length(q);
  const float theta = rho * 0.5f * fov;
  if (rho < 1e-9f) return v.forward;
  const Vec3 side = (q.x / rho) * v.right - (q.y / rho) * v.up;
  return glm::normalize(std::cos(theta) * v.forward + std::sin(theta) * side);
}

std::optional<Vec2> fisheye_point(const ViewFrame& v, const Vec3& d, float fov) {
  const float theta = std::acos(std::clamp(glm::dot(d, v.forward), -1.0f, 1.0f));
  if (theta > 0.5f * fov) return std::nullopt;
  const Vec2 side(glm::dot(d, v.right), -glm::dot(d, v.up));
  const float len = glm::length(side);
  if (len < 1e-9f) return Vec2(0.0f);
  return side / len * (theta / (0.5f * fov));
}

}  // namespace tilf::capture
