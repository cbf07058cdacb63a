#pragma once
// The one vector-math vocabulary of tilf: glm, single precision (Embree's), with a few
// helpers that glm lacks. Scene frame: right-handed, +Y up, metres (DESIGN.md §3).
#include <glm/geometric.hpp>
#include <glm/mat3x3.hpp>
#include <glm/mat4x4.hpp>
#include <glm/trigonometric.hpp>
#include <glm/vec2.hpp>
#include <glm/vec3.hpp>
#include <glm/vector_relational.hpp>

#include <cmath>
#include <numbers>

namespace tilf {

using Vec2 = glm::vec2;
using Vec3 = glm::vec3;
using Mat3 = glm::mat3;
using Mat4 = glm::mat4;
using Rgb = glm::vec3;  // linear radiance per channel

inline constexpr float kPi = std::numbers::pi_v<float>;
inline constexpr float kInvPi = 1.0f / kPi;

// x − x is 0 for every finite x and NaN for NaN and ±Inf, so one compare answers for all three
// (the path tracer asks this several times a bounce).
inline bool is_finite(const Vec3& v) {
  return (v.x - v.x) + (v.y - v.y) + (v.z - v.z) == 0.0f;
}

// std::fmax's answer (a NaN operand is ignored), written out: GCC calls libm for fmax, and the
// path tracer takes several of these per bounce.
inline float fmax_inline(float a, float b) {
  return a >= b ? a : (std::isnan(b) ? a : b);
}

// a · b + c, fused (one rounding, one instruction) where the CPU compiled for has FMA. The
// build never contracts a · b + c on its own (TilfTargets.cmake), so every place that says
// mul_add rounds the same way however it was inlined.
inline float mul_add(float a, float b, float c) {
#ifdef __FMA__
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

inline float max_component(const Vec3& v) {
  return fmax_inline(v.x, fmax_inline(v.y, v.z));
}

// Rec. 709 luminance of linear RGB.
inline float luminance(const Rgb& c) {
  return 0.2126f * c.r + 0.7152f * c.g + 0.0722f * c.b;
}

// Axis-aligned box.
struct Bounds3 {
  Vec3 lo{INFINITY};
  Vec3 hi{-INFINITY};

  void extend(const Vec3& p) {
    lo = glm::min(lo, p);
    hi = glm::max(hi, p);
  }
  bool empty() const { return lo.x > hi.x || lo.y > hi.y || lo.z > hi.z; }
  bool contains(const Vec3& p) const {
    return p.x >= lo.x && p.y >= lo.y && p.z >= lo.z && p.x <= hi.x && p.y <= hi.y && p.z <= hi.z;
  }
  Vec3 extent() const { return hi - lo; }
};

}  // namespace tilf
