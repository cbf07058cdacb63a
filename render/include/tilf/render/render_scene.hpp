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
  std::optional<Interaction> intersect(const Ray& ray) const;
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
  struct GeomRef {
    int surface = -1;
    int light = -1;
  };
  // Fills it (default-constructed) with what intersect() reports for Embree's hit of ray.
  void interaction(const Ray& ray, const Hit& hit, Interaction& it) const;

  Scene scene_;
  RayScene rays_;
  std::vector<GeomRef> geoms_;                   // indexed by Embree geometry id
  std::vector<std::vector<Vec3>> face_normals_;  // unit, per surface and triangle
  float epsilon_ = 1e-4f;
};

}  // namespace tilf
