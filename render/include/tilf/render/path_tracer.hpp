#pragma once
// Unidirectional path tracer: next-event estimation and BSDF sampling combined by multiple
// importance sampling (power heuristic), Russian roulette after a few bounces.
#include <tilf/render/incident_light.hpp>
#include <tilf/render/light.hpp>
#include <tilf/render/radiance_estimator.hpp>
#include <tilf/render/render_scene.hpp>
#include <tilf/render/rng.hpp>

#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace tilf {

enum class LightStrategy {
  Mis,       // NEE + BSDF sampling, weighted (the default)
  NeeOnly,   // emitters reached by BSDF sampling are ignored (after the camera ray)
  BsdfOnly,  // no shadow rays; emission only where BSDF-sampled paths hit emitters
};

struct PathTracerOptions {
  int max_depth = 16;      // scattering events
  int rr_start_depth = 3;  // Russian roulette from this depth on
  LightStrategy strategy = LightStrategy::Mis;
  bool camera_sees_lights = true;  // emitters hit by the primary ray contribute
};

// What a path met, for differential rendering (ObjectRenderer): surfaces [0, watched) are
// watched; touched says whether the path hit one of them or had any shadow ray blocked. A path
// that touched nothing gives the same value, from the same random numbers, in any scene that
// differs only by the watched surfaces.
struct PathWatch {
  int watched = 0;
  bool touched = false;
};

// A vertex draws as many random numbers whatever the lights are (how many, where, which way,
// how bright, on or off, as long as there is one): renders of two light states follow the same
// paths, on which the differences DCP takes between them rely.
class PathTracer final : public RadianceEstimator {
 public:
  PathTracer(const RenderScene& scene, const IncidentLight& incident,
             PathTracerOptions options = {});

  // Radiance arriving at ray.origin along -ray.dir. Never NaN or Inf (such samples are dropped
  // and counted). counts, if given, is incremented.
  Rgb radiance(const Ray& ray, Rng& rng, RayCounts* counts = nullptr) const override {
    return radiance(ray, rng, counts, nullptr);
  }
  // The same, reporting what the path met (watch may be null) and, in direct if given, the part
  // of the radiance that reached the first surface straight from an emitter, or that it emits
  // itself (compositing's direct layer; the rest is indirect).
  Rgb radiance(const Ray& ray, Rng& rng, RayCounts* counts, PathWatch* watch,
               Rgb* direct = nullptr) const;
  // The same values as radiance() one by one; the camera rays traced as coherent Embree
  // streams, which Embree's packet kernels answer faster than one by one.
  void radiance_batch(std::span<CameraSample> samples, std::span<Rgb> out,
                      RayCounts& counts) const override;

  const RenderScene& scene() const { return scene_; }
  const PathTracerOptions& options() const { return options_; }

 private:
  struct Path;     // one path's state between bounces (path_tracer.cpp)
  struct Shading;  // the frame at a path's vertex

  // The steps of a path (trace()): scatter() at each vertex the path's ray reached (hit empty:
  // it escaped), then resolve_shadow() if it left a shadow ray, until the path is done;
  // finish() gives its value. The vertex's steps take its BSDF as a type (path_tracer.cpp):
  // any Material through its virtual calls, or a plain diffuse one inline.
  void trace(Path& path, const std::optional<Interaction>& first) const;
  void scatter(Path& path, const std::optional<Interaction>& hit) const;
  bool reach(Path& path, const std::optional<Interaction>& hit) const;
  template <class Bsdf>
  void shade(Path& path, const Interaction& hit, const Shading& shading, const Bsdf& bsdf) const;
  template <class Bsdf>
  void sample_direct(Path& path, const Interaction& hit, const Shading& shading,
                     const Bsdf& bsdf) const;
  template <class Bsdf>
  void sample_next(Path& path, const Interaction& hit, const Shading& shading,
                   const Bsdf& bsdf) const;
  void resolve_shadow(Path& path, bool blocked) const;
  Rgb finish(Path& path, RayCounts* counts, Rgb* direct) const;

  // Picks a light in proportion to its power (alias-free: a CDF over few lights).
  int choose_light(Rng& rng, float& pmf) const;
  float light_pmf(int light) const;

  const RenderScene& scene_;
  const IncidentLight& incident_;
  PathTracerOptions options_;
  std::vector<float> light_cdf_;
  std::vector<LightSampler> lights_;  // per scene light
};

}  // namespace tilf
