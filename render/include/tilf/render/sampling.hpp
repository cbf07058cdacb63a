#pragma once
// Warps of uniform samples in [0,1)^2 to directions and points, with their densities.
#include <tilf/render/math.hpp>

#include <algorithm>

namespace tilf {

// (cos x, sin x) for |x| <= π/4 by Taylor polynomials (degree 10 and 9: truncation below
// 2e-9, under float rounding), without the call into libm the general sincos needs. Horner
// steps as mul_add: half the latency on every bounce where there is FMA.
[[gnu::always_inline]] inline Vec2 cos_sin_quarter(float x) {
  const float x2 = x * x;
  float c = mul_add(x2, -1.0f / 3628800, 1.0f / 40320);
  c = mul_add(x2, c, -1.0f / 720);
  c = mul_add(x2, c, 1.0f / 24);
  c = mul_add(x2, c, -1.0f / 2);
  c = mul_add(x2, c, 1.0f);
  float s = mul_add(x2, 1.0f / 362880, -1.0f / 5040);
  s = mul_add(x2, s, 1.0f / 120);
  s = mul_add(x2, s, -1.0f / 6);
  s = mul_add(x2, s, 1.0f);
  return {c, x * s};
}

// Shirley–Chiu concentric map onto the unit disk. The larger coordinate is the radius and the
// other sets the angle within its quadrant, one division and one polynomial for both cases
// (GCC still branches on which case it is).
inline Vec2 sample_uniform_disk(const Vec2& u) {
  const Vec2 o = 2.0f * u - Vec2(1.0f);
  const bool x_major = std::abs(o.x) > std::abs(o.y);
  const float r = x_major ? o.x : o.y;
  if (r == 0.0f) return Vec2(0.0f);  // the centre: both are zero
  // x major: θ = π/4 · y/x. y major: θ = π/2 − φ with φ = π/4 · x/y, so (cos θ, sin θ) is
  // (sin φ, cos φ).
  const Vec2 cs = cos_sin_quarter((kPi / 4.0f) * ((x_major ? o.y : o.x) / r));
  return r * Vec2(x_major ? cs.x : cs.y, x_major ? cs.y : cs.x);
}

// Local frame, z up.
inline Vec3 sample_cosine_hemisphere(const Vec2& u) {
  const Vec2 d = sample_uniform_disk(u);
  const float z = std::sqrt(std::max(0.0f, 1.0f - d.x * d.x - d.y * d.y));
  return {d.x, d.y, z};
}
inline float cosine_hemisphere_pdf(float cos_theta) {
  return std::max(cos_theta, 0.0f) * kInvPi;
}

inline Vec3 sample_uniform_sphere(const Vec2& u) {
  const float z = 1.0f - 2.0f * u.x;
  const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
  const float phi = 2.0f * kPi * u.y;
  return {r * std::cos(phi), r * std::sin(phi), z};
}
inline constexpr float kUniformSpherePdf = 1.0f / (4.0f * kPi);

// Veach's power heuristic (β = 2) for MIS between two strategies with one sample each.
inline float power_heuristic(float pdf_a, float pdf_b) {
  const float a = pdf_a * pdf_a;
  const float b = pdf_b * pdf_b;
  return a + b > 0.0f ? a / (a + b) : 0.0f;
}

}  // namespace tilf
