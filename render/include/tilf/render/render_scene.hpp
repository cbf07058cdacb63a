#pragma once
// A Scene compiled for ray tracing: one Embree geometry per surface and per light emitter,
// and the hit → surface/material/light lookup. Immutable after construction; thread-safe.
#include <tilf/render/embree.hpp>
#include <tilf/render/scene.hpp>

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace tilf {

struct Interaction {
  Vec3 p{0.0f};
  Vec3 ng{0.0f};  // unit geometric normal (as modelled: the side the normal faces is "front")
  Vec3 ns{0.0f};  // unit shading normal
  Vec2 uv{0.0f};
  float t = 0.0f;
  int surface = -1;  // index into Scene::surfaces, or -1
  int light = -1;    // index into Scene::lights when the emitter was hit, or -1
  const Material* material = nullptr;
};

class RenderScene {
 public:
  RenderScene(const EmbreeDevice& device, Scene scene);

  const Scene& scene() const { return scene_; }
  // Inline below, with interaction(): every bounce of a path goes through them. The second form
  // fills out in place (empty: nothing hit), for loops that keep one.
  std::optional<Interaction> intersect(const Ray& ray) const;
  void intersect(const Ray& ray, std::optional<Interaction>& out) const;
  // True when something blocks the open segment between a and b (ends offset by epsilon).
  bool occluded(const Vec3& a, const Vec3& b) const;
  const RayScene& rays() const { return rays_; }

  // Batch forms, the same answers as the single-ray ones (equal within the rounding of Embree's
  // packet kernels for coherent rays): out[i] for rays[i].
  void intersect(std::span<const Ray> rays, std::span<std::optional<Interaction>> out,
                 RayScene::Coherence coherence = RayScene::Coherence::Incoherent) const;
  // The ray occluded(a, b) traces between a and b; empty when they are too close to block.
  std::optional<Ray> segment(const Vec3& a, const Vec3& b) const;

  // Offset for spawning rays off surfaces, scaled to the scene's size.
  float epsilon() const { return epsilon_; }

 private:
  // What a hit on one Embree geometry resolves to, gathered in one place so that a hit costs
  // one lookup. Triangle surfaces have mesh and normals; spheres and emitters neither.
  struct Geom {
    int surface = -1;
    int light = -1;
    const Material* material = nullptr;
    const TriangleMesh* mesh = nullptr;
    const Vec3* face_normals = nullptr;  // unit, per triangle
    // Per triangle: the unit shading normal where it is the same over the whole triangle
    // (flat meshes, quads), else zero: interpolated from the vertex normals.
    const Vec3* flat_normals = nullptr;
  };
  // Sets every field of it to what intersect() reports for Embree's hit of ray.
  void interaction(const Ray& ray, const Hit& hit, Interaction& it) const;
  void emitter_interaction(const Geom& g, Interaction& it) const;
  void sphere_interaction(const Geom& g, Interaction& it) const;
  void smooth_normal(const Geom& g, const glm::uvec3& tri, float b1, float b2,
                     Interaction& it) const;

  Scene scene_;
  RayScene rays_;
  std::vector<Geom> geoms_;                      // indexed by Embree geometry id
  std::vector<std::vector<Vec3>> face_normals_;  // per surface (the Geoms point into them)
  std::vector<std::vector<Vec3>> flat_normals_;  // per surface with vertex normals
  float epsilon_ = 1e-4f;
};

inline std::optional<Interaction> RenderScene::intersect(const Ray& ray) const {
  std::optional<Interaction> out;
  intersect(ray, out);  // filled in place: no copy on the way out
  return out;
}

inline void RenderScene::intersect(const Ray& ray, std::optional<Interaction>& out) const {
  const auto hit = rays_.intersect(ray);
  if (!hit) {
    out.reset();
    return;
  }
  // One already there is overwritten, not built anew: interaction() sets every field.
  interaction(ray, *hit, out ? *out : out.emplace());
}

inline void RenderScene::interaction(const Ray& ray, const Hit& hit, Interaction& it) const {
  const Geom& g = geoms_[hit.geom_id];
  it.t = hit.t;
  it.light = g.light;
  it.surface = g.surface;
  it.material = g.material;
  // From the ray, also on triangles: interpolating the vertices waits on four loads one after
  // the other, and the distance's float error (~1e-7 of it) is far below the offset a path's
  // next ray leaves from (epsilon()).
  it.p = ray.origin + hit.t * ray.dir;
  if (g.mesh == nullptr) {
    if (g.light >= 0)
      emitter_interaction(g, it);
    else
      sphere_interaction(g, it);
    return;
  }
  const TriangleMesh& m = *g.mesh;
  const float b1 = hit.uv.x, b2 = hit.uv.y;
  it.ng = g.face_normals[hit.prim_id];
  const Vec3 flat = g.flat_normals[hit.prim_id];
  if (flat.x != 0.0f || flat.y != 0.0f || flat.z != 0.0f)
    it.ns = flat;
  else
    smooth_normal(g, m.indices[hit.prim_id], b1, b2, it);
  if (m.uvs.empty()) {
    it.uv = Vec2(b1, b2);
  } else {
    const glm::uvec3 tri = m.indices[hit.prim_id];
    it.uv = (1.0f - b1 - b2) * m.uvs[tri.x] + b1 * m.uvs[tri.y] + b2 * m.uvs[tri.z];
  }
}

}  // namespace tilf
