#include "microfacet.hpp"

#include <tilf/render/material.hpp>

namespace tilf {
namespace {

namespace mf = microfacet;

// Single-scattering rough GGX conductor: f cos θi = F(wo·h) D(h) G2(wo, wi) / (4 wo.z), sampled
// through the visible normals so that the weight is F G2 / G1(wo) <= 1. Energy lost to
// multiple scattering between microfacets is not returned (it darkens very rough metals).
class Conductor final : public Material {
 public:
  Conductor(const Rgb& f0, float roughness)
      : f0_(mf::clamp_reflectance(f0, 1.0f)), alpha_(mf::clamp_alpha(roughness)) {}

  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    if (!mf::reflects(wo, wi)) return Rgb(0.0f);
    const Vec3 h = glm::normalize(wo + wi);
    return mf::fresnel_schlick(f0_, glm::dot(wo, h)) *
           mf::specular_eval_without_fresnel(wo, wi, h, alpha_);
  }

  float pdf(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    if (!mf::reflects(wo, wi)) return 0.0f;
    return mf::visible_reflection_pdf(wo, glm::normalize(wo + wi), alpha_);
  }

  BsdfSample sample(const Vec3& wo, const Vec2&, float, const Vec2& u) const override {
    if (!mf::above(wo)) return {};
    const Vec3 wi = mf::reflect(wo, mf::sample_visible_normal(wo, alpha_, u));
    if (!mf::above(wi)) return {};  // reflected below the horizon: shadowed, absorbed
    // The half vector recomputed from wi, as pdf() does, so sample().pdf equals pdf(wo, wi).
    const Vec3 h = glm::normalize(wo + wi);
    const float density = mf::visible_reflection_pdf(wo, h, alpha_);
    if (!(density > 0.0f) || !std::isfinite(density)) return {};
    // eval / pdf with D and the 1/(4 wo.z) cancelled.
    const Rgb weight =
        mf::fresnel_schlick(f0_, glm::dot(wo, h)) * mf::smith_g2_over_g1(wo, wi, alpha_);
    if (!(max_component(weight) > 0.0f)) return {};
    return BsdfSample{wi, density, weight, false};
  }

  std::optional<GlossyLobe> glossy_lobe() const override {
    return GlossyLobe{GlossyLobe::Kind::Conductor, alpha_, 1.0f, f0_};
  }
  Rgb diffuse_albedo(const Vec2&) const override { return Rgb(0.0f); }

 private:
  Rgb f0_;
  float alpha_;
};

}  // namespace

MaterialPtr make_conductor(const Rgb& f0, float roughness) {
  return std::make_shared<Conductor>(f0, roughness);
}

MaterialPtr make_glossy_lobe(const GlossyLobe& lobe) {
  return lobe.kind == GlossyLobe::Kind::Conductor
             ? make_conductor(lobe.f0, lobe.roughness)
             : make_plastic(Rgb(0.0f), lobe.roughness, lobe.ior);
}

}  // namespace tilf
