#pragma once
// A light probe: a lat-long image of the radiance arriving at one point (DESIGN.md §3), with
// the probe's pose. Captured for real or rendered; the ILF is built from a set of them.
#include <tilf/render/image.hpp>
#include <tilf/render/latlong.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <vector>

namespace tilf {

// A bilinear lookup between pixel centres of a width × height lat-long image in scene-frame
// direction d (unit): the corner pixel (x0, y0) and the fractions towards (x0 + 1, y0 + 1),
// wrapping in azimuth and clamping at the poles. orientation: image frame → scene frame.
struct LatLongCorner {
  int x0 = 0, y0 = 0;  // x0 in [0, width), y0 in [0, height)
  float tx = 0.0f, ty = 0.0f;
};
inline LatLongCorner latlong_corner(const Mat3& orientation, int width, int height, const Vec3& d) {
  const Vec2 uv = latlong_uv(glm::transpose(orientation) * d);
  const float fx = uv.x * width - 0.5f;
  const float fy = std::clamp(uv.y * height - 0.5f, 0.0f, static_cast<float>(height - 1));
  const int x0 = static_cast<int>(std::floor(fx));  // in [-1, width): u is in [0, 1)
  const int y0 = static_cast<int>(fy);
  // Wrapped without a division: DCP's capture views call this for every view they read.
  const int wrapped = x0 < 0 ? x0 + width : (x0 >= width ? x0 - width : x0);
  return {wrapped, y0, fx - static_cast<float>(x0), fy - static_cast<float>(y0)};
}

// The four pixels (row-major indices) that lookup blends, with their weights.
struct LatLongTaps {
  std::array<std::size_t, 4> pixel{};
  std::array<float, 4> weight{};
};
inline LatLongTaps latlong_taps(const Mat3& orientation, int width, int height, const Vec3& d) {
  const auto [x0, y0, tx, ty] = latlong_corner(orientation, width, height, d);
  const auto w = static_cast<std::size_t>(width);
  const auto xa = static_cast<std::size_t>(x0);
  const std::size_t xb = xa + 1 == w ? 0 : xa + 1;
  const std::size_t r0 = static_cast<std::size_t>(y0) * w;
  const std::size_t r1 = static_cast<std::size_t>(std::min(y0 + 1, height - 1)) * w;
  return {{r0 + xa, r0 + xb, r1 + xa, r1 + xb},
          {(1.0f - ty) * (1.0f - tx), (1.0f - ty) * tx, ty * (1.0f - tx), ty * tx}};
}

struct LightProbe {
  int id = 0;
  Vec3 position{0.0f};
  Mat3 orientation{1.0f};  // probe frame → scene frame (columns: probe x, y, z axes)
  Image image;             // lat-long, width = 2 · height
  // Per pixel (row-major): 1 measured, 0 masked (a mirror ball's blind spot, the camera's
  // reflection, outside a fisheye's circle); empty: every pixel measured. A masked pixel's
  // value is not a measurement.
  std::vector<std::uint8_t> valid;

  // Direction (scene frame) at the centre of pixel (x, y).
  Vec3 pixel_direction(int x, int y) const {
    return orientation *
           latlong_direction(Vec2((x + 0.5f) / image.width, (y + 0.5f) / image.height));
  }

  LatLongTaps taps(const Vec3& d) const {
    return latlong_taps(orientation, image.width, image.height, d);
  }

  // Radiance arriving from scene-frame direction d (unit): bilinear between pixel centres.
  Rgb radiance(const Vec3& d) const {
    const LatLongTaps t = taps(d);
    Rgb out(0.0f);
    for (int i = 0; i < 4; ++i)
      out += t.weight[i] * image.pixels[t.pixel[i]];
    return out;
  }
};

}  // namespace tilf
