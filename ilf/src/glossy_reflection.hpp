#pragma once
// What a glossy lobe reflects of the light models: the view-dependent part of a surface atlas
// texel (surface_atlas.hpp), shared by the atlas's build (fitting each texel's scale) and its
// lookups (adding it back towards the query's direction).
#include <tilf/render/light.hpp>
#include <tilf/render/material.hpp>
#include <tilf/render/onb.hpp>

#include <span>

namespace tilf::ilf::detail {

// Radiance the lobe at wall point y (normal n: the side its viewers are on) reflects of the
// lights towards wo (unit, away from the wall). Each light is sampled once at its centre
// (a lobe of roughness 0.1 blurs a small lamp far more than its size), unless
// blocked(y, point on the light) says something lies between.
template <class Blocked>
Rgb reflect_lights(const Material& lobe, const Vec3& y, const Vec3& n, const Vec3& wo,
                   std::span<const Light> lights, const Blocked& blocked) {
  const Onb frame = Onb::from_normal(n);
  const Vec3 wo_local = frame.to_local(wo);
  if (!(wo_local.z > 0.0f)) return Rgb(0.0f);
  Rgb out(0.0f);
  for (const Light& light : lights) {
    const LightSample s = sample_light(light, y, Vec2(0.5f));
    if (!(s.pdf > 0.0f) || !is_finite(s.radiance) || !(max_component(s.radiance) > 0.0f)) continue;
    const Vec3 wi_local = frame.to_local(s.wi);
    if (!(wi_local.z > 0.0f)) continue;
    const Rgb f = lobe.eval(wo_local, wi_local, Vec2(0.0f));
    if (!(max_component(f) > 0.0f) || blocked(y, s.point)) continue;
    out += f * s.radiance / s.pdf;
  }
  return is_finite(out) ? out : Rgb(0.0f);
}

}  // namespace tilf::ilf::detail
