#pragma once
// Non-negative values in 16 bits, as IEEE half precision (10 mantissa bits, rounded to nearest
// even: each value within 2^-11 of itself), for DCP's large arrays that need no more (issue 22:
// the form factors, the capture views' albedo). Values below a half's smallest normal (2^-14)
// are stored as 0, so that no decode meets a denormal.
#include <algorithm>
#include <bit>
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

}  // namespace tilf::ilf
