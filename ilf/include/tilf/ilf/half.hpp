#pragma once
// Non-negative values in 16 bits, as IEEE half precision (10 mantissa bits, rounded to nearest
// even: each value within 2^-11 of itself), for DCP's large arrays that need no more (issue 22:
// the form factors, the capture views' albedo). Values below a half's smallest normal (2^-14)
// are stored as 0, so that no decode meets a denormal.
#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstdint>

namespace tilf::ilf {

// from_half_shifted(h) · kHalfShift = from_half(h).
inline constexpr float kHalfShift = 0x1p112f;

// x in [0, 65504] (larger is clamped; NaN and below 2^-14 give 0).
inline std::uint16_t to_half(float x) {
  if (!(x >= 0x1p-14f)) return 0;
  std::uint32_t b = std::bit_cast<std::uint32_t>(std::min(x, 65504.0f));
  b += 0x0FFFu + ((b >> 13) & 1u);  // round to nearest even at the 10th mantissa bit
  return static_cast<std::uint16_t>((b >> 13) - (112u << 10));  // rebias the exponent 127 → 15
}
// The value / 2^112: the half's bits put in a float's place, one shift (a normal float for
// every non-zero h).
inline float from_half_shifted(std::uint16_t h) {
  return std::bit_cast<float>(static_cast<std::uint32_t>(h) << 13);
}
inline float from_half(std::uint16_t h) {
  return from_half_shifted(h) * kHalfShift;
}

// Non-negative RGB in 32 bits, a 9-bit mantissa per channel and a shared 5-bit exponent (the
// RGB9E5 of OpenGL's EXT_texture_shared_exponent): each channel within 2^-9 of the largest
// (where that is at least 2^-15; below, the exponent runs out), for the capture views' albedo.
// Stored as two 16-bit halves, so that it packs with them.
inline std::array<std::uint16_t, 2> to_rgb9e5(float r, float g, float b) {
  // Into [0, 511/512 · 2^16], the largest value; NaN gives 0.
  const auto clamp = [](float x) { return x > 0.0f ? std::min(x, 65408.0f) : 0.0f; };
  const float rc = clamp(r), gc = clamp(g), bc = clamp(b);
  const float top = std::max({rc, gc, bc});
  if (!(top >= 0x1p-24f)) return {0, 0};
  int e = std::max(-16, std::ilogb(top)) + 16;  // biased by 15, plus one
  if (std::lround(std::ldexp(top, 24 - e)) == 512) ++e;
  const auto m = [&](float x) {
    return static_cast<std::uint32_t>(std::min(511L, std::lround(std::ldexp(x, 24 - e))));
  };
  const std::uint32_t bits =
      m(rc) | (m(gc) << 9) | (m(bc) << 18) | (static_cast<std::uint32_t>(e) << 27);
  return {static_cast<std::uint16_t>(bits & 0xFFFFu), static_cast<std::uint16_t>(bits >> 16)};
}
inline std::array<float, 3> from_rgb9e5(const std::array<std::uint16_t, 2>& q) {
  const std::uint32_t bits = q[0] | (std::uint32_t{q[1]} << 16);
  const float scale = std::ldexp(1.0f, static_cast<int>(bits >> 27) - 24);
  return {static_cast<float>(bits & 0x1FFu) * scale,
          static_cast<float>((bits >> 9) & 0x1FFu) * scale,
          static_cast<float>((bits >> 18) & 0x1FFu) * scale};
}

}  // namespace tilf::ilf
