#include "probe_views.hpp"

#include <tilf/render/latlong.hpp>

#include <algorithm>
#include <cmath>

namespace tilf::ilf::detail {
namespace {

constexpr int kGrid = 5;  // points per side of a pixel's footprint, edges included

// The footprint of pixel (x, y) as a kGrid × kGrid grid of directions; visit(d) true stops.
template <class Visit>
bool any_footprint_direction(const Mat3& orientation, int width, int height, int x, int y,
                             const Visit& visit) {
  for (int j = 0; j < kGrid; ++j) {
    for (int i = 0; i < kGrid; ++i) {
      const Vec2 uv((x + i / (kGrid - 1.0f)) / width, (y + j / (kGrid - 1.0f)) / height);
      if (visit(orientation * latlong_direction(uv))) return true;
    }
  }
  return false;
}

// Whether the line from origin along unit d passes through the light's emitter widened by
// `pad` radians: within the angle of its disk (point, spot), or through its rectangle grown
// by what pad subtends where the line meets its plane (rect).
bool passes_near(const Light& l, const Vec3& origin, const Vec3& d, float disk_angle, float pad) {
  const Vec3 to = l.position - origin;
  if (l.type != LightType::Rect)
    return glm::dot(d, glm::normalize(to)) >= std::cos(std::min(disk_angle + pad, kPi));
  const float cos_n = glm::dot(d, l.direction);
  if (std::abs(cos_n) < 1e-4f) return false;
  const float t = glm::dot(to, l.direction) / cos_n;
  if (!(t > 0.0f)) return false;
  const Vec3 q = origin + t * d - l.position;
  const float grow = t * std::tan(std::min(pad, 1.5f)) / std::max(std::abs(cos_n), 0.1f);
  const Vec3 bitangent = glm::cross(l.direction, l.tangent);
  return std::abs(glm::dot(q, l.tangent)) <= 0.5f * l.width + grow &&
         std::abs(glm::dot(q, bitangent)) <= 0.5f * l.height + grow;
}

}  // namespace

std::vector<std::uint8_t> light_footprints(const Vec3& position, const Mat3& orientation, int width,
                                           int height, std::span<const Light> lights,
                                           float margin_pixels) {
  std::vector<std::uint8_t> mask(static_cast<std::size_t>(width) * height, 0);
  const float pixel = kPi / static_cast<float>(height);
  // Each grid point stands for the patch around it, half a grid diagonal wide.
  const float pad = std::max(margin_pixels, 0.0f) * pixel + 0.71f * pixel / (kGrid - 1);
  for (const Light& l : lights) {
    const Vec3 to = l.position - position;
    const float dist = glm::length(to);
    const float size = l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
    if (!(dist > size)) continue;
    const Vec3 axis = to / dist;
    const float disk_angle = std::asin(size / dist);
    // A pixel's footprint lies within 0.71 pixel of its centre; the disk bounds a rect.
    const float cos_near = std::cos(std::min(disk_angle + pad + 0.75f * pixel, kPi));
    for (int y = 0; y < height; ++y) {
      for (int x = 0; x < width; ++x) {
        std::uint8_t& m = mask[static_cast<std::size_t>(y) * width + x];
        const Vec3 centre =
            orientation * latlong_direction(Vec2((x + 0.5f) / width, (y + 0.5f) / height));
        if (m || glm::dot(centre, axis) < cos_near) continue;
        if (any_footprint_direction(orientation, width, height, x, y, [&](const Vec3& d) {
              return passes_near(l, position, d, disk_angle, pad);
            }))
          m = 1;
      }
    }
  }
  return mask;
}

FilledProbe without_lights(const LightProbe& probe, std::span<const Light> lights,
                           float margin_pixels) {
  FilledProbe out{probe, light_footprints(probe.position, probe.orientation, probe.image.width,
                                          probe.image.height, lights, margin_pixels)};
  // A masked pixel (probe.valid) measured nothing: filled in, and avoided, as a lamp's are.
  for (std::size_t i = 0; i < probe.valid.size() && i < out.filled.size(); ++i)
    if (probe.valid[i] == 0) out.filled[i] = 1;
  Image& img = out.probe.image;
  const int w = img.width, h = img.height;
  std::size_t holes = static_cast<std::size_t>(std::count(out.filled.begin(), out.filled.end(), 1));
  std::vector<std::uint8_t> open = out.filled;  // still to fill
  while (holes > 0) {
    std::vector<std::pair<std::size_t, Rgb>> filled;
    for (int y = 0; y < h; ++y) {
      for (int x = 0; x < w; ++x) {
        if (!open[y * w + x]) continue;
        Rgb sum(0.0f);
        int n = 0;
        for (int dy = -1; dy <= 1; ++dy) {
          const int yy = y + dy;
          if (yy < 0 || yy >= h) continue;
          for (int dx = -1; dx <= 1; ++dx) {
            const int xx = (x + dx + w) % w;  // azimuth wraps
            if (!open[yy * w + xx]) {
              sum += img.at(xx, yy);
              ++n;
            }
          }
        }
        if (n > 0)
          filled.emplace_back(static_cast<std::size_t>(y) * w + x, sum / static_cast<float>(n));
      }
    }
    if (filled.empty()) break;  // the lights cover the whole probe: nothing to fill from
    for (const auto& [i, v] : filled) {
      img.pixels[i] = v;
      open[i] = 0;
    }
    holes -= filled.size();
  }
  return out;
}

}  // namespace tilf::ilf::detail
