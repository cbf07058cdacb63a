// LightSampler: the same samples as the free functions, and a spot's early rejection only where
// sampling finds no radiance.
#include <cstring>

#include <gtest/gtest.h>

#include <tilf/render/light.hpp>
#include <tilf/render/rng.hpp>

namespace tilf {
namespace {

Light tilted_spot(float cone_deg, float radius) {
  Light l;
  l.type = LightType::Spot;
  l.position = Vec3(0.3f, 5.5f, -0.2f);
  l.direction = glm::normalize(Vec3(0.2f, -1.0f, 0.1f));
  l.emission = Rgb(100.0f);
  l.radius = radius;
  l.cone_angle = glm::radians(cone_deg);
  l.falloff = 0.2f;
  return l;
}

TEST(LightSampler, SpotRejectsOnlyWhereNoSampleGivesRadiance) {
  Rng rng(5, 1);
  for (const float cone : {10.0f, 30.0f, 120.0f, 179.0f}) {
    for (const float radius : {0.01f, 0.1f, 1.0f}) {
      const Light l = tilted_spot(cone, radius);
      const LightSampler sampler(l);
      int rejected = 0;
      for (int i = 0; i < 4000; ++i) {
        // Points around the light, many of them close to the cone's edge and to the disk.
        const float scale = i % 2 == 0 ? 6.0f : 3.0f * radius;
        const Vec3 ref =
            l.position +
            scale * (2.0f * Vec3(rng.uniform(), rng.uniform(), rng.uniform()) - Vec3(1.0f));
        if (sampler.may_light(ref)) continue;
        ++rejected;
        for (int k = 0; k < 16; ++k) {
          const LightSample s = sample_light(l, ref, rng.uniform2());
          ASSERT_FALSE(s.pdf > 0.0f && max_component(s.radiance) > 0.0f)
              << "cone " << cone << " radius " << radius << " ref " << ref.x << " " << ref.y << " "
              << ref.z;
        }
      }
      if (cone < 150.0f) {
        EXPECT_GT(rejected, 400) << "cone " << cone << " radius " << radius;
      }
    }
  }
}

TEST(LightSampler, AnswersAsTheFreeFunctions) {
  Light point;
  point.position = Vec3(1.0f, 2.0f, 0.0f);
  Light rect;
  rect.type = LightType::Rect;
  rect.position = Vec3(0.0f, 3.0f, 0.0f);
  rect.two_sided = true;
  Rng rng(9, 2);
  for (const Light& l : {point, rect, tilted_spot(40.0f, 0.2f)}) {
    const LightSampler sampler(l);
    for (int i = 0; i < 200; ++i) {
      const Vec3 ref(4.0f * rng.uniform() - 2.0f, 2.0f * rng.uniform(),
                     4.0f * rng.uniform() - 2.0f);
      const Vec2 u = rng.uniform2();
      const LightSample a = sampler.sample(ref, u), b = sample_light(l, ref, u);
      EXPECT_EQ(std::memcmp(&a, &b, sizeof a), 0);
      EXPECT_EQ(sampler.pdf(ref, b.point), light_pdf(l, ref, b.point));
      const Rgb ra = sampler.radiance(-b.wi), rb = light_radiance(l, b.point, -b.wi);
      EXPECT_EQ(std::memcmp(&ra, &rb, sizeof ra), 0);
    }
  }
}

}  // namespace
}  // namespace tilf
