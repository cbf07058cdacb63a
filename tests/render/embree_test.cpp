#include <gtest/gtest.h>
#include <tilf/render/embree.hpp>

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

}  // namespace
}  // namespace tilf
