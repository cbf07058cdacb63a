#include <gtest/gtest.h>
#include <tilf/render/embree.hpp>
#include <tilf/render/onb.hpp>

#include <array>
#include <cmath>
#include <vector>

namespace tilf {
namespace {

// One triangle in the plane z = 2, covering the origin's line of sight.
RayScene one_triangle(const EmbreeDevice& device) {
  RayScene scene(device);
  const std::array<Vec3, 3> v{Vec3(-1, -1, 2), Vec3(1, -1, 2), Vec3(0, 1, 2)};
  const std::array<glm::uvec3, 1> i{glm::uvec3(0, 1, 2)};
  scene.add_triangles(v, i);
  scene.commit();
  return scene;
}

TEST(Embree, RayHitsTriangleAtTheRightDistance) {
  const EmbreeDevice device;
  const RayScene scene = one_triangle(device);
  const auto hit = scene.intersect(Ray{Vec3(0.0f, 0.0f, -1.0f), Vec3(0.0f, 0.0f, 1.0f)});
  ASSERT_TRUE(hit.has_value());
  EXPECT_NEAR(hit->t, 3.0f, 1e-5f);
  EXPECT_EQ(hit->geom_id, 0u);
  EXPECT_EQ(hit->prim_id, 0u);
  EXPECT_GT(std::abs(glm::normalize(hit->ng).z), 0.999f);
}

TEST(Embree, MissAndOcclusionRespectTfar) {
  const EmbreeDevice device;
  const RayScene scene = one_triangle(device);
  EXPECT_FALSE(scene.intersect(Ray{Vec3(5, 0, -1), Vec3(0, 0, 1)}).has_value());
  EXPECT_TRUE(scene.occluded(Ray{Vec3(0, 0, -1), Vec3(0, 0, 1), 0.0f, 10.0f}));
  EXPECT_FALSE(scene.occluded(Ray{Vec3(0, 0, -1), Vec3(0, 0, 1), 0.0f, 2.5f}));
}

TEST(Embree, BatchMatchesSingleRays) {
  const EmbreeDevice device;
  const RayScene scene = one_triangle(device);
  std::vector<Ray> rays;
  for (int k = 0; k < 1000; ++k) {
    const float x = -1.5f + 3.0f * static_cast<float>(k) / 999.0f;
    rays.push_back(Ray{Vec3(x, 0.0f, 0.0f), Vec3(0, 0, 1)});
  }
  std::vector<Hit> hits(rays.size());
  std::vector<std::uint8_t> blocked(rays.size());
  scene.intersect(rays, hits);
  scene.occluded(rays, blocked);
  int n_hits = 0;
  for (std::size_t k = 0; k < rays.size(); ++k) {
    const auto single = scene.intersect(rays[k]);
    ASSERT_EQ(single.has_value(), hits[k].valid()) << k;
    ASSERT_EQ(blocked[k] != 0, hits[k].valid()) << k;
    if (single) {
      EXPECT_EQ(single->t, hits[k].t);
    }
    n_hits += hits[k].valid() ? 1 : 0;
  }
  // The triangle spans x in [-0.5, 0.5] at y = 0: a third of the rays' range.
  EXPECT_NEAR(n_hits, 333, 3);
}

TEST(Embree, DegenerateTrianglesAndNanRaysAreHarmless) {
  const EmbreeDevice device;
  RayScene scene(device);
  const std::array<Vec3, 3> v{Vec3(0, 0, 1), Vec3(1, 1, 1), Vec3(2, 2, 1)};  // collinear
  const std::array<glm::uvec3, 2> i{glm::uvec3(0, 1, 2), glm::uvec3(0, 0, 0)};
  scene.add_triangles(v, i);
  scene.commit();
  EXPECT_FALSE(scene.intersect(Ray{Vec3(1, 1, 0), Vec3(0, 0, 1)}).has_value());
  EXPECT_FALSE(scene.intersect(Ray{Vec3(NAN, 0, 0), Vec3(0, 0, 1)}).has_value());
  EXPECT_FALSE(scene.occluded(Ray{Vec3(0, 0, 0), Vec3(NAN, NAN, NAN)}));
}

// Each field of a single ray spoilt on its own: a miss and no occlusion, never Embree's abort.
TEST(Embree, EveryNonFiniteOrOutOfRangeRayFieldIsAMiss) {
  const EmbreeDevice device;
  const RayScene scene = one_triangle(device);
  const Ray good{Vec3(0, 0, -1), Vec3(0, 0, 1)};
  ASSERT_TRUE(scene.intersect(good).has_value());
  ASSERT_TRUE(scene.occluded(good));
  std::vector<Ray> bad;
  for (int axis = 0; axis < 3; ++axis) {
    for (const float v : {NAN, INFINITY, -INFINITY}) {
      Ray r = good;
      r.origin[axis] = v;
      bad.push_back(r);
      r = good;
      r.dir[axis] = v;
      bad.push_back(r);
    }
  }
  for (const float t : {NAN, -1.0f}) {
    Ray r = good;
    r.tnear = t;
    bad.push_back(r);
  }
  Ray r = good;
  r.tfar = NAN;
  bad.push_back(r);
  r = good;
  r.origin.z = -2e18f;  // beyond the bound Embree asserts on
  r.tfar = 4e18f;
  bad.push_back(r);
  for (std::size_t i = 0; i < bad.size(); ++i) {
    EXPECT_FALSE(scene.intersect(bad[i]).has_value()) << "ray " << i;
    EXPECT_FALSE(scene.occluded(bad[i])) << "ray " << i;
  }
}

TEST(Embree, OutOfRangeIndicesAreRejected) {
  const EmbreeDevice device;
  RayScene scene(device);
  const std::array<Vec3, 3> v{Vec3(0), Vec3(1, 0, 0), Vec3(0, 1, 0)};
  const std::array<glm::uvec3, 1> i{glm::uvec3(0, 1, 3)};
  EXPECT_THROW(scene.add_triangles(v, i), std::invalid_argument);
}

TEST(Embree, NonFiniteRaysInABatchAreMisses) {
  const EmbreeDevice device;
  const RayScene scene = one_triangle(device);
  const std::vector<Ray> rays{
      Ray{Vec3(0, 0, -1), Vec3(0, 0, 1)}, Ray{Vec3(0, INFINITY, -1), Vec3(0, 0, 1)},
      Ray{Vec3(0, 0, -1), Vec3(0, 0, 1), NAN, 10.0f}, Ray{Vec3(0, 0, -1), Vec3(0, 0, 1)}};
  std::vector<Hit> hits(rays.size());
  std::vector<std::uint8_t> blocked(rays.size());
  scene.intersect(rays, hits);
  scene.occluded(rays, blocked);
  EXPECT_TRUE(hits[0].valid());
  EXPECT_FALSE(hits[1].valid());
  EXPECT_FALSE(hits[2].valid());
  EXPECT_TRUE(hits[3].valid());
  EXPECT_EQ(blocked, (std::vector<std::uint8_t>{1, 0, 0, 1}));
}

// A disc of radius 0.5 tilted 5 m over a large floor (y = 0): rays along its normal through points
// of its plane, from both sides, singly and in batches, for intersection and occlusion.
TEST(Embree, DiscsAreExactCirclesHitFromBothSides) {
  const EmbreeDevice device;
  RayScene scene(device);
  const std::array<Vec3, 4> floor{Vec3(-50, 0, -50), Vec3(50, 0, -50), Vec3(50, 0, 50),
                                  Vec3(-50, 0, 50)};
  const std::array<glm::uvec3, 2> tris{glm::uvec3(0, 1, 2), glm::uvec3(0, 2, 3)};
  const std::uint32_t floor_id = scene.add_triangles(floor, tris);
  const Vec3 center(0.2f, 5.0f, -0.1f), normal = glm::normalize(Vec3(0.3f, 1.0f, 0.2f));
  const float radius = 0.5f;
  EXPECT_THROW(scene.add_disc(center, 0.0f, normal), std::invalid_argument);
  EXPECT_THROW(scene.add_disc(center, radius, Vec3(0.0f)), std::invalid_argument);
  EXPECT_THROW(scene.add_disc(Vec3(NAN), radius, normal), std::invalid_argument);
  const std::uint32_t disc_id = scene.add_disc(center, radius, normal);
  scene.commit();
  const Onb frame = Onb::from_normal(normal);
  for (int k = 0; k < 16; ++k) {
    const float phi = 2.0f * kPi * (static_cast<float>(k) + 0.3f) / 16.0f;
    const Vec3 along = std::cos(phi) * frame.s + std::sin(phi) * frame.t;
    // Inside the rim, just outside it, and at the square's corners (45° from its sides).
    for (const float rho : {0.0f, 0.3f, 0.998f, 1.003f, 1.3f}) {
      const Vec3 q = center + rho * radius * along;
      const bool on_disc = rho < 1.0f;
      for (const float side : {1.0f, -1.0f}) {
        const Ray ray{q + 3.0f * side * normal, -side * normal};
        const auto hit = scene.intersect(ray);
        std::vector<Hit> batch(1);
        scene.intersect(std::span(&ray, 1), batch);
        const bool blocked = scene.occluded(Ray{ray.origin, ray.dir, 0.0f, 3.5f});
        EXPECT_EQ(blocked, on_disc) << rho << " " << side;
        if (on_disc) {
          ASSERT_TRUE(hit.has_value());
          EXPECT_EQ(hit->geom_id, disc_id);
          EXPECT_NEAR(hit->t, 3.0f, 1e-4f);
          EXPECT_GT(std::abs(glm::dot(glm::normalize(hit->ng), normal)), 0.9999f);
          EXPECT_EQ(batch[0].geom_id, disc_id);
        } else if (side > 0.0f) {  // from above: on to the floor
          ASSERT_TRUE(hit.has_value());
          EXPECT_EQ(hit->geom_id, floor_id);
          EXPECT_EQ(batch[0].geom_id, floor_id);
        } else {  // from below, away from the floor
          EXPECT_FALSE(hit.has_value());
          EXPECT_FALSE(batch[0].valid());
        }
      }
    }
  }
}

}  // namespace
}  // namespace tilf
