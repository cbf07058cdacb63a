#include "probe_views.hpp"

#include <tilf/render/latlong.hpp>

#include <cmath>

namespace tilf::ilf::detail {
namespace {

// Whether the footprint of pixel (x, y) reaches within `angle` of the unit direction `axis`:
// its 5 × 5 grid of points (edges included), each standing for the patch around it, half a
// grid diagonal wide.
bool footprint_near(const Mat3& orientation, int width, int height, int x, int y, const Vec3& axis,
                    float angle) {
  constexpr int kGrid = 5;
  const float step = kPi / static_cast<float>(height) / (kGrid - 1);
  const float cos_limit = std::cos(std::min(angle + 0.71f * step, kPi));
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Vec2 uv((x + i / (kGrid - 1.0f)) / width, (y + j / (kGrid - 1.0f)) / height);
      if (glm::dot(orientation * latlong_direction(uv), axis) >= cos_limit) return true;
    }
  }
  return false;
}

}  // namespace

std::vector<std::uint8_t> light_footprints(const Vec3& position, const Mat3& orientation, int width,
                                           int height, std::span<const Light> lights,
                                           float margin_pixels) {
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width) * height, 0);
  const float pixel = kPi / static_cast<float>(height);
  for (const Light& l : lights) {
    const Vec3 to = l.position - position;
    const float dist = glm::length(to);
    const float size = l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
    if (!(dist > size)) continue;
    const Vec3 axis = to / dist;
    const float angle = std::asin(size / dist) + std::max(margin_pixels, 0.0f) * pixel;
    // A pixel's footprint lies within 0.71 pixel of its centre.
    const float cos_near = std::cos(std::min(angle + 0.75f * pixel, kPi));
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        std::uint8_t& m = mask[static_cast<std::size_t>(y) * width + x];
        const Vec3 centre =
            orientation * latlong_direction(Vec2((x + 0.5f) / width, (y + 0.5f) / height));
        if (m || glm::dot(centre, axis) < cos_near) continue;
        if (footprint_near(orientation, width, height, x, y, axis, angle)) m = 1;
      }
    }
  }
  return mask;
}

}  // namespace tilf::ilf::detail
