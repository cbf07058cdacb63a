#include <algorithm>

#include "microfacet.hpp"

#include <tilf/render/material.hpp>
#include <tilf/render/sampling.hpp>

namespace tilf {
namespace {

namespace mf = microfacet;

// Each lobe keeps at least this share of the samples, which bounds the sampling weight
// (eval over the mixture pdf) whichever lobe dominates.
constexpr float kMinLobeProbability = 0.05f;
// Beyond any real dielectric; keeps the Fresnel terms finite for absurd inputs.
constexpr float kMaxIor = 100.0f;

// A Lambertian base under a rough dielectric interface:
//   f cos θi = F(wo·h) D G2 / (4 wo.z) + (1 - F(wo.z)) (1 - F(wi.z)) ρ cos θi / π.
// The base only receives what the coat transmits on the way in and only shows what it
// transmits on the way out, so the total stays below the incident energy; the product form
// keeps the BRDF reciprocal. Light reflected back down by the coat's underside is dropped.
class Plastic final : public Material {
 public:
  Plastic(const Rgb& diffuse, float roughness, float ior)
      : diffuse_(mf::clamp_reflectance(diffuse, mf::kMaxDiffuseAlbedo)),
        alpha_(mf::clamp_alpha(roughness)),
        eta_(ior > 1.0f ? std::min(ior, kMaxIor) : 1.0f) {}

  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    if (!mf::reflects(wo, wi)) return Rgb(0.0f);
    return eval_reflecting(wo, wi);
  }

  float pdf(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    if (!mf::reflects(wo, wi)) return 0.0f;
    return pdf_reflecting(wo, wi, specular_probability(wo));
  }

  BsdfSample sample(const Vec3& wo, const Vec2&, float u_lobe, const Vec2& u) const override {
    if (!mf::above(wo)) return {};
    const float p_spec = specular_probability(wo);
    const Vec3 wi = u_lobe < p_spec ? mf::reflect(wo, mf::sample_visible_normal(wo, alpha_, u))
                                    : sample_cosine_hemisphere(u);
    if (!mf::above(wi)) return {};
    // One-sample MIS over the two lobes: the weight uses the whole BSDF and the mixture pdf,
    // whichever lobe produced wi.
    const float density = pdf_reflecting(wo, wi, p_spec);
    if (!(density > 0.0f) || !std::isfinite(density)) return {};
    const Rgb weight = eval_reflecting(wo, wi) / density;
    if (!is_finite(weight) || !(max_component(weight) > 0.0f)) return {};
    return BsdfSample{wi, density, weight, false};
  }

  std::optional<GlossyLobe> glossy_lobe() const override {
    return GlossyLobe{GlossyLobe::Kind::Dielectric, alpha_, eta_, Rgb(0.0f)};
  }
  Rgb diffuse_albedo(const Vec2&) const override { return diffuse_; }

 private:
  // Needs reflects(wo, wi).
  Rgb eval_reflecting(const Vec3& wo, const Vec3& wi) const {
    const Vec3 h = glm::normalize(wo + wi);
    const float specular = mf::fresnel_dielectric(glm::dot(wo, h), eta_) *
                           mf::specular_eval_without_fresnel(wo, wi, h, alpha_);
    const float transmitted =
        (1.0f - mf::fresnel_dielectric(wo.z, eta_)) * (1.0f - mf::fresnel_dielectric(wi.z, eta_));
    return Rgb(specular) + diffuse_ * (transmitted * wi.z * kInvPi);
  }

  float pdf_reflecting(const Vec3& wo, const Vec3& wi, float p_spec) const {
    const float specular = mf::visible_reflection_pdf(wo, glm::normalize(wo + wi), alpha_);
    return p_spec * specular + (1.0f - p_spec) * cosine_hemisphere_pdf(wi.z);
  }

  // Proportional to each lobe's share of the reflected energy at wo, roughly.
  float specular_probability(const Vec3& wo) const {
    const float f = mf::fresnel_dielectric(wo.z, eta_);
    const float base = (1.0f - f) * max_component(diffuse_);
    if (base <= 0.0f) return 1.0f;
    return std::clamp(f / (f + base), kMinLobeProbability, 1.0f - kMinLobeProbability);
  }

  Rgb diffuse_;
  float alpha_;
  float eta_;
};

}  // namespace

MaterialPtr make_plastic(const Rgb& diffuse, float roughness, float ior) {
  return std::make_shared<Plastic>(diffuse, roughness, ior);
}

}  // namespace tilf
