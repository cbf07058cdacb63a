#include <cstring>

#include <gtest/gtest.h>
#include "test_scenes.hpp"
#include "test_support.hpp"

#include <tilf/render/latlong.hpp>
#include <tilf/render/renderer.hpp>

namespace tilf {
namespace {

using test::same_bits;

Scene lit_floor() {
  Scene sc = test::floor_scene(0.5f);
  sc.lights.push_back(test::point_light("bulb", Vec3(0, 2, 0), 10.0f, 0.05f));
  return sc;
}

TEST(Renderer, SameSeedSameImageBitForBit) {
  const EmbreeDevice device;
  const RenderScene rs(device, lit_floor());
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const Camera cam = Camera::look_at(Vec3(0, 3, 4), Vec3(0), Vec3(0, 1, 0), glm::radians(50.0f));
  RenderSettings s;
  s.width = 48;
  s.height = 32;
  s.seed = 42;
  const Image a = render_image(tracer, cam, s, 4);
  const Image b = render_image(tracer, cam, s, 4);
  EXPECT_TRUE(same_bits(a, b));
  s.seed = 43;
  EXPECT_FALSE(same_bits(a, render_image(tracer, cam, s, 4)));
}

TEST(Renderer, ProgressivePassesEqualOneLongPass) {
  const EmbreeDevice device;
  const RenderScene rs(device, lit_floor());
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const Camera cam = Camera::look_at(Vec3(0, 3, 4), Vec3(0), Vec3(0, 1, 0), glm::radians(50.0f));
  RenderSettings s;
  s.width = 24;
  s.height = 16;
  ProgressiveRender progressive(tracer, cam, s);
  progressive.add_samples(3);
  progressive.add_samples(5);
  EXPECT_EQ(progressive.samples(), 8);
  const Image once = render_image(tracer, cam, s, 8);
  const Image twice = progressive.image();
  for (std::size_t i = 0; i < once.size(); ++i) {
    for (int c = 0; c < 3; ++c)
      ASSERT_NEAR(twice.pixels[i][c], once.pixels[i][c], 1e-5f * (1.0f + once.pixels[i][c]));
  }
  EXPECT_GT(progressive.ray_counts().closest, 8u * 24u * 16u - 1u);
}

TEST(Renderer, ProbeShowsASmallEmitterAtItsPixel) {
  Scene sc;  // nothing but one bulb, seen from a probe at the origin
  const Vec3 dir = glm::normalize(Vec3(0.6f, 0.3f, -0.5f));
  sc.lights.push_back(test::point_light("bulb", 4.0f * dir, 1.0f, 0.3f));  // 1.5 pixels in radius
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  RenderSettings s;
  s.width = 128;
  s.height = 64;
  const Image probe = render_image(tracer, Camera::probe(Vec3(0)), s, 16);
  // The radiance-weighted mean direction of the image points at the bulb ...
  Vec3 centroid(0.0f);
  for (int y = 0; y < s.height; ++y) {
    for (int x = 0; x < s.width; ++x) {
      const Vec2 uv((x + 0.5f) / s.width, (y + 0.5f) / s.height);
      centroid += probe.at(x, y).g * latlong_pixel_solid_angle(y, s.width, s.height) *
                  latlong_direction(uv);
    }
  }
  EXPECT_GT(glm::dot(glm::normalize(centroid), dir), std::cos(0.01f));
  // ... and the pixel holding that direction, fully covered, shows the radiance I / (π r²).
  const Vec2 uv = latlong_uv(dir);
  const Rgb seen = probe.at(static_cast<int>(uv.x * s.width), static_cast<int>(uv.y * s.height));
  EXPECT_NEAR(seen.g, 1.0f / (kPi * 0.09f), 0.01f / (kPi * 0.09f));
}

}  // namespace
}  // namespace tilf
