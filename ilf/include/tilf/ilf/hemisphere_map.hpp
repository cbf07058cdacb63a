#pragma once
// Equal-area map between the unit square and the hemisphere around local +z (Shirley–Chiu
// concentric disk, lifted by Lambert's projection): every direction bin of an ILF face covers
// the same solid angle, and the square's border is the horizon.
#include <tilf/render/math.hpp>
#include <tilf/render/sampling.hpp>

#include <algorithm>

namespace tilf::ilf {

inline Vec3 square_to_hemisphere(const Vec2& s) {
  const Vec2 d = sample_uniform_disk(s);
  const float r2 = std::min(1.0f, d.x * d.x + d.y * d.y);
  const float k = std::sqrt(2.0f - r2);
  return {d.x * k, d.y * k, 1.0f - r2};
}

// Inverse for z >= 0 (directions below the horizon clamp to it).
inline Vec2 hemisphere_to_square(const Vec3& w) {
  const float z = std::clamp(w.z, 0.0f, 1.0f);
  const float planar = std::sqrt(w.x * w.x + w.y * w.y);
  if (planar <= 0.0f) return {0.5f, 0.5f};
  const float r = std::sqrt(1.0f - z);  // disk radius
  const float dx = w.x / planar * r, dy = w.y / planar * r;
  // Inverse of sample_uniform_disk, wedge by wedge: right/left when |x| dominates, else top/bottom.
  constexpr float k4_pi = 4.0f / kPi;
  float a, b;
  if (std::abs(dx) >= std::abs(dy)) {
    const float sign = dx >= 0.0f ? 1.0f : -1.0f;
    a = sign * r;
    b = a * k4_pi * std::atan2(sign * dy, sign * dx);
  } else {
    const float sign = dy >= 0.0f ? 1.0f : -1.0f;
    b = sign * r;
    a = b * k4_pi * (0.5f * kPi - std::atan2(sign * dy, sign * dx));
  }
  return {std::clamp(0.5f * (a + 1.0f), 0.0f, 1.0f), std::clamp(0.5f * (b + 1.0f), 0.0f, 1.0f)};
}

}  // namespace tilf::ilf
