// What RenderScene reports for a hit: the shading normal interpolated from the vertex normals,
// also where they are the same over a triangle (answered from a per-triangle table), and the
// geometric normal where a mesh has none.
#include <gtest/gtest.h>

#include <tilf/render/render_scene.hpp>

#include "test_support.hpp"

#include <cmath>
#include <optional>

namespace tilf {
namespace {

// Two triangles in the plane z = 0, seen by rays along +z: the first with one tilted normal
// at all three vertices, the second with three different ones.
Scene two_triangles(bool with_normals) {
  Scene sc;
  sc.materials.push_back(make_lambertian(Rgb(0.5f)));
  sc.material_names.push_back("grey");
  Surface s;
  s.name = "pair";
  s.mesh.positions = {Vec3(0, 0, 0), Vec3(1, 0, 0), Vec3(0, 1, 0),
                      Vec3(2, 0, 0), Vec3(3, 0, 0), Vec3(2, 1, 0)};
  s.mesh.indices = {glm::uvec3(0, 1, 2), glm::uvec3(3, 4, 5)};
  if (with_normals) {
    const Vec3 tilted(0.0f, 0.6f, 0.8f);
    s.mesh.normals = {2.0f * tilted, 2.0f * tilted, 2.0f * tilted,  // unnormalised on purpose
                      Vec3(0, 0, 1), Vec3(1, 0, 1), Vec3(0, 1, 1)};
  }
  sc.surfaces.push_back(std::move(s));
  return sc;
}

Interaction hit_at(const RenderScene& scene, float x, float y) {
  const auto it = scene.intersect(Ray{Vec3(x, y, -1.0f), Vec3(0.0f, 0.0f, 1.0f)});
  EXPECT_TRUE(it.has_value());
  return it.value_or(Interaction{});
}

TEST(RenderScene, ShadingNormalsAreTheVertexNormalsInterpolatedWhetherEqualOrNot) {
  const EmbreeDevice device;
  const RenderScene scene(device, two_triangles(true));
  // The first triangle: the same normal everywhere, normalised.
  for (const Vec2 p : {Vec2(0.2f, 0.2f), Vec2(0.7f, 0.1f), Vec2(0.05f, 0.9f)}) {
    const Interaction it = hit_at(scene, p.x, p.y);
    expect_vec(it.ns, Vec3(0.0f, 0.6f, 0.8f), 1e-6f);
    expect_vec(it.ng, Vec3(0.0f, 0.0f, 1.0f));
    expect_vec(it.p, Vec3(p, 0.0f));
  }
  // The second: barycentric (b0, b1, b2) of (2 + b1, b2) weights the three normals.
  for (const Vec2 b : {Vec2(0.2f, 0.3f), Vec2(0.6f, 0.1f), Vec2(0.1f, 0.8f)}) {
    const Interaction it = hit_at(scene, 2.0f + b.x, b.y);
    const float b0 = 1.0f - b.x - b.y;
    const Vec3 n = b0 * Vec3(0, 0, 1) + b.x * Vec3(1, 0, 1) + b.y * Vec3(0, 1, 1);
    expect_vec(it.ns, glm::normalize(n), 1e-6f);
    EXPECT_NEAR(glm::length(it.ns), 1.0f, 1e-6f);
  }
}

TEST(RenderScene, AMeshWithoutNormalsShadesWithItsFaceNormal) {
  const EmbreeDevice device;
  const RenderScene scene(device, two_triangles(false));
  for (const Vec2 p : {Vec2(0.2f, 0.2f), Vec2(2.3f, 0.4f)}) {
    const Interaction it = hit_at(scene, p.x, p.y);
    expect_vec(it.ns, Vec3(0.0f, 0.0f, 1.0f));
    expect_vec(it.ng, it.ns);
    EXPECT_EQ(it.surface, 0);
    EXPECT_NE(it.material, nullptr);
  }
}

void expect_same(const std::optional<Interaction>& a, const std::optional<Interaction>& b) {
  ASSERT_EQ(a.has_value(), b.has_value());
  if (!a) return;
  EXPECT_EQ(a->p, b->p);
  EXPECT_EQ(a->ng, b->ng);
  EXPECT_EQ(a->ns, b->ns);
  EXPECT_EQ(a->uv, b->uv);
  EXPECT_EQ(a->t, b->t);
  EXPECT_EQ(a->surface, b->surface);
  EXPECT_EQ(a->light, b->light);
  EXPECT_EQ(a->material, b->material);
}

// The in-place form overwrites what the optional holds: every field as a fresh intersect() gives,
// whichever kind of hit came before (a triangle's texture coordinates before an emitter's).
TEST(RenderScene, IntersectInPlaceOverwritesEveryField) {
  Scene sc = two_triangles(true);
  Light spot;
  spot.id = "spot";
  spot.type = LightType::Spot;
  spot.position = Vec3(5.0f, 0.0f, 1.0f);
  spot.direction = Vec3(0.0f, 0.0f, -1.0f);
  spot.radius = 0.5f;
  sc.lights.push_back(spot);
  const EmbreeDevice device;
  const RenderScene scene(device, sc);
  const auto up_from = [](float x, float y) { return Ray{Vec3(x, y, -1.0f), Vec3(0, 0, 1)}; };
  std::optional<Interaction> reused;
  for (const Ray& ray : {up_from(2.3f, 0.4f), up_from(5.1f, 0.1f), up_from(0.2f, 0.2f),
                         up_from(9.0f, 9.0f), up_from(5.0f, -0.2f), up_from(2.1f, 0.7f)}) {
    scene.intersect(ray, reused);
    expect_same(reused, scene.intersect(ray));
  }
  EXPECT_EQ(scene.intersect(up_from(5.1f, 0.1f))->light, 0);
  EXPECT_EQ(scene.intersect(up_from(5.1f, 0.1f))->uv, Vec2(0.0f));
  EXPECT_FALSE(scene.intersect(up_from(9.0f, 9.0f)).has_value());
}

}  // namespace
}  // namespace tilf
