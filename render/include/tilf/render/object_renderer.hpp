#pragma once
// Synthetic objects rendered into a captured room (docs/rendering.md). Only what render knows
// is needed: an IncidentLight for rays that leave the local scene, the light models, the
// room's geometry and the capture region in which the incident light's lookups are valid.
//
// - Object pixels: path tracing of the local scene (the objects, the catcher surfaces and the
//   lights' emitters); rays that leave it take the incident light; direct light comes from the
//   light models by next-event estimation with MIS and shadow rays against the local scene,
//   never from the incident light (PathTracer; emitters are in the local scene, so rays that
//   would meet a light hit its emitter and never ask the incident light).
// - Catcher pixels (differential rendering): the incident light's view of the catcher, plus
//   (objects + catcher) − (catcher alone), both traced with the same random numbers, so that
//   paths the objects do not touch cancel exactly and only shadows and bounce light remain.
// - Other pixels: the room as the incident light shows it (room_view).
#include <tilf/render/incident_light.hpp>
#include <tilf/render/objects.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/radiance_estimator.hpp>
#include <tilf/render/render_scene.hpp>

#include <optional>
#include <vector>

namespace tilf {

struct ObjectRenderOptions {
  PathTracerOptions paths;  // for paths from the objects and the catcher
  bool camera_sees_lights = true;
  // false: catcher pixels show the simulated catcher (objects + catcher) instead of the
  // differential estimate (for comparisons).
  bool differential = true;
};

// What a camera ray meets first.
enum class ViewKind { Nothing, Room, Light, Catcher, Object };

// One camera sample, split as compositing needs it (frame_layers.hpp).
struct ViewSample {
  ViewKind kind = ViewKind::Nothing;  // Room also for Nothing where the incident light answers
                                      // anywhere (it needs no room hit)
  Rgb value{0.0f};                    // the frame's sample (what radiance() returns)
  Rgb room{0.0f};    // the same sample without the objects (0 on an object): what the capture
                     // shows, or a light's emitter
  Rgb direct{0.0f};  // on an object: the part of value from emitters straight to its surface
};

class ObjectRenderer final : public RadianceEstimator {
 public:
  // room: the captured room's surfaces and materials (its own lights are not used; the catcher
  // keeps the room's material). lights: the light models at the state rendered. incident: must
  // outlive the renderer. Objects must lie inside region (SceneError at "objects[i]"), catcher
  // names must be room surfaces (SceneError at "catcher[i]").
  ObjectRenderer(const EmbreeDevice& device, const Scene& room, const ObjectSet& objects,
                 std::vector<Light> lights, const IncidentLight& incident, const Bounds3& region,
                 ObjectRenderOptions options = {});

  Rgb radiance(const Ray& camera_ray, Rng& rng, RayCounts* counts = nullptr) const override {
    return sample(camera_ray, rng, counts).value;
  }
  // The same sample, with its compositing parts. Every part is finite and ≥ 0.
  ViewSample sample(const Ray& camera_ray, Rng& rng, RayCounts* counts = nullptr) const;
  ViewKind view(const Ray& camera_ray) const;
  // The room without the objects along a camera ray, as the incident light shows it. Where the
  // ray crosses the region before meeting the room, the lookup is along the ray itself (exact);
  // otherwise the room point it meets is looked at from the region's centre (or, if the room
  // hides it from there, from the region's point nearest to it): exact for diffuse walls.
  Rgb room_view(const Ray& camera_ray, RayCounts* counts = nullptr) const;

  const RenderScene& local_scene() const { return local_; }
  const Bounds3& region() const { return region_; }

 private:
  struct First {
    ViewKind kind = ViewKind::Nothing;
    std::optional<Interaction> room, local;
  };
  // room_or_nothing: tell Room from Nothing even where the incident light answers anywhere
  // (and so needs no room hit to show the room).
  First first(const Ray& ray, RayCounts& counts, bool room_or_nothing) const;
  Rgb room_view(const Ray& ray, const std::optional<Interaction>& room_hit,
                RayCounts& counts) const;
  // The catcher's differential estimate (ViewSample::value) over its room view (::room).
  Rgb differential_catcher(const Ray& camera_ray, const Rgb& room, Rng& rng,
                           RayCounts& counts) const;

  Bounds3 region_;
  std::vector<int> catcher_index_;  // room surfaces
  int object_count_ = 0;
  std::vector<bool> room_catcher_;  // per room surface: part of the catcher
  RenderScene room_;                // the room's surfaces, for camera rays and room views
  RenderScene local_;               // objects + catcher + emitters
  RenderScene catcher_;             // catcher + emitters
  const IncidentLight& incident_;
  ObjectRenderOptions options_;
  const BlackIncidentLight black_;
  // dark_tracer_: the local scene without incident light, to learn cheaply whether a catcher
  // path meets the objects at all (most do not: then no lookup is needed).
  PathTracer local_tracer_, catcher_tracer_, dark_tracer_;
};

}  // namespace tilf
