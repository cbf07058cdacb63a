#pragma once
// A light probe: a lat-long image of the radiance arriving at one point (DESIGN.md §3), with
// the probe's pose. Captured for real or rendered; the ILF is built from a set of them.
#include <tilf/render/image.hpp>
#include <tilf/render/latlong.hpp>

#include <algorithm>

namespace tilf {

struct LightProbe {
  int id = 0;
  Vec3 position{0.0f};
  Mat3 orientation{1.0f};  // probe frame → scene frame (columns: probe x, y, z axes)
  Image image;             // lat-long, width = 2 · height

  // Direction (scene frame) at the centre of pixel (x, y).
  Vec3 pixel_direction(int x, int y) const {
    return orientation *
           latlong_direction(Vec2((x + 0.5f) / image.width, (y + 0.5f) / image.height));
  }

  // Radiance arriving from scene-frame direction d (unit): bilinear between pixel centres,
  // wrapping in azimuth and clamping at the poles.
  Rgb radiance(const Vec3& d) const {
    const Vec2 uv = latlong_uv(glm::transpose(orientation) * d);
    const float fx = uv.x * image.width - 0.5f;
    const float fy =
        std::clamp(uv.y * image.height - 0.5f, 0.0f, static_cast<float>(image.height - 1));
    const int x0 = static_cast<int>(std::floor(fx));
    const int y0 = static_cast<int>(fy);
    const float tx = fx - static_cast<float>(x0);
    const float ty = fy - static_cast<float>(y0);
    const int xa = (x0 % image.width + image.width) % image.width;
    const int xb = (xa + 1) % image.width;
    const int y1 = std::min(y0 + 1, image.height - 1);
    return (1.0f - ty) * ((1.0f - tx) * image.at(xa, y0) + tx * image.at(xb, y0)) +
           ty * ((1.0f - tx) * image.at(xa, y1) + tx * image.at(xb, y1));
  }
};

}  // namespace tilf
