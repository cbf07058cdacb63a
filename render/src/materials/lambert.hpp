#pragma once
// The ideal diffuse lobe, inline: the Lambertian materials answer through it, and the path
// tracer shades a constant Lambertian (Material::plain_diffuse) with it directly, so both give
// the same numbers bit for bit.
#include <tilf/render/material.hpp>
#include <tilf/render/sampling.hpp>

#include "microfacet.hpp"

namespace tilf::lambert {

inline Rgb eval(const Rgb& albedo, const Vec3& wo, const Vec3& wi) {
  if (!microfacet::reflects(wo, wi)) return Rgb(0.0f);
  return albedo * (wi.z * kInvPi);
}

inline float pdf(const Vec3& wo, const Vec3& wi) {
  return microfacet::reflects(wo, wi) ? cosine_hemisphere_pdf(wi.z) : 0.0f;
}

// sample() past its checks of wo and the albedo, from wi = sample_cosine_hemisphere(u) drawn
// already: for wo above the surface and an albedo that reflects something (plain_diffuse() is
// set only for those).
inline BsdfSample sample_reflecting(const Rgb& albedo, const Vec3& wi) {
  BsdfSample s;
  // Only the height to test: a non-finite u leaves a NaN disk point and z = 0 below it.
  if (!(wi.z >= microfacet::kMinCos)) return s;
  s.wi = wi;
  s.pdf = cosine_hemisphere_pdf(wi.z);
  s.weight = albedo;  // f cos / pdf = (albedo / π) cos / (cos / π): exactly the albedo
  return s;
}

inline BsdfSample sample(const Rgb& albedo, const Vec3& wo, const Vec2& u) {
  if (!microfacet::above(wo) || max_component(albedo) <= 0.0f) return {};
  return sample_reflecting(albedo, sample_cosine_hemisphere(u));
}

}  // namespace tilf::lambert
