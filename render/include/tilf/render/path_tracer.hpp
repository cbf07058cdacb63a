#pragma once
// Unidirectional path tracer: next-event estimation and BSDF sampling combined by multiple
// importance sampling (power heuristic), Russian roulette after a few bounces.
#include <tilf/render/incident_light.hpp>
#include <tilf/render/render_scene.hpp>
#include <tilf/render/rng.hpp>

#include <cstdint>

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

struct RayCounts {
  std::uint64_t closest = 0;
  std::uint64_t occlusion = 0;
  std::uint64_t dropped = 0;  // path samples that went non-finite and were discarded
  RayCounts& operator+=(const RayCounts& o) {
    closest += o.closest;
    occlusion += o.occlusion;
    dropped += o.dropped;
    return *this;
  }
};

class PathTracer {
 public:
  PathTracer(const RenderScene& scene, const IncidentLight& incident,
             PathTracerOptions options = {});

  // Radiance arriving at ray.origin along -ray.dir. Never NaN or Inf (such samples are dropped
  // and counted). counts, if given, is incremented.
  Rgb radiance(const Ray& ray, Rng& rng, RayCounts* counts = nullptr) const;

  const RenderScene& scene() const { return scene_; }
  const PathTracerOptions& options() const { return options_; }

 private:
  // Picks a light in proportion to its power (alias-free: a CDF over few lights).
  int choose_light(float u, float& pmf) const;
  float light_pmf(int light) const;

  const RenderScene& scene_;
  const IncidentLight& incident_;
  PathTracerOptions options_;
  std::vector<float> light_cdf_;
};

}  // namespace tilf
