#include <gtest/gtest.h>

#include "test_support.hpp"

#include <tilf/render/camera.hpp>
#include <tilf/render/latlong.hpp>

namespace tilf {
namespace {

using test::expect_vec;

TEST(LatLong, AnchorsOfTheDesignConvention) {
  expect_vec(latlong_direction({0.0f, 0.5f}), Vec3(0, 0, -1));  // u = 0: -Z
  expect_vec(latlong_direction({0.25f, 0.5f}), Vec3(1, 0, 0));  // a quarter turn: +X
  expect_vec(latlong_direction({0.5f, 0.5f}), Vec3(0, 0, 1));
  expect_vec(latlong_direction({0.75f, 0.5f}), Vec3(-1, 0, 0));
  expect_vec(latlong_direction({0.3f, 0.0f}), Vec3(0, 1, 0));  // v = 0: +Y
  expect_vec(latlong_direction({0.3f, 1.0f}), Vec3(0, -1, 0));
}

TEST(LatLong, EveryPixelCentreRoundTrips) {
  const int w = 64, h = 32;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Vec2 uv((x + 0.5f) / w, (y + 0.5f) / h);
      const Vec3 d = latlong_direction(uv);
      ASSERT_NEAR(glm::length(d), 1.0f, 1e-6f);
      const Vec2 back = latlong_uv(d);
      ASSERT_EQ(static_cast<int>(back.x * w), x);
      ASSERT_EQ(static_cast<int>(back.y * h), y);
    }
  }
}

TEST(LatLong, PixelSolidAnglesSumToTheSphere) {
  const int w = 128, h = 64;
  double total = 0.0;
  for (int y = 0; y < h; ++y)
    total += w * latlong_pixel_solid_angle(y, w, h);
  EXPECT_NEAR(total, 4.0 * kPi, 1e-4);
}

TEST(Camera, PerspectiveLooksAtItsTarget) {
  const Camera cam =
      Camera::look_at(Vec3(0, 1, 5), Vec3(0, 1, 0), Vec3(0, 1, 0), glm::radians(60.0f));
  expect_vec(cam.generate({0.5f, 0.5f}, 1.0f).dir, Vec3(0, 0, -1));
  // Top edge of the film is tan(30°) up; the right edge tan(30°) · aspect to the right.
  const Vec3 top = cam.generate({0.5f, 0.0f}, 2.0f).dir;
  EXPECT_NEAR(top.y / -top.z, std::tan(glm::radians(30.0f)), 1e-5f);
  const Vec3 right = cam.generate({1.0f, 0.5f}, 2.0f).dir;
  EXPECT_NEAR(right.x / -right.z, 2.0f * std::tan(glm::radians(30.0f)), 1e-5f);
  EXPECT_THROW(Camera::look_at(Vec3(0), Vec3(0), Vec3(0, 1, 0), 1.0f), std::invalid_argument);
}

TEST(Camera, ProbeMapsFilmThroughTheLatLongFormula) {
  const Camera probe = Camera::probe(Vec3(1, 2, 3));
  const Ray r = probe.generate({0.25f, 0.5f}, 2.0f);
  expect_vec(r.origin, Vec3(1, 2, 3));
  expect_vec(r.dir, Vec3(1, 0, 0));
}

}  // namespace
}  // namespace tilf
