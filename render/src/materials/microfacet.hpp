#pragma once
// Pieces shared by the reflection models in this folder: the hemisphere test and reflectance
// sanitising every material applies, Fresnel, and the isotropic GGX (Trowbridge–Reitz)
// distribution with height-correlated Smith masking and visible-normal sampling (Heitz 2018).
// Local frame: z = shading normal, directions unit length and pointing away from the surface.
#include <algorithm>
#include <cmath>

#include <tilf/render/math.hpp>

namespace tilf::microfacet {

// Directions closer to the tangent plane than this reflect nothing: the 1/cos θ factors of
// the microfacet terms would otherwise overflow single precision.
inline constexpr float kMinCos = 1e-6f;
// Below this alpha, D and the pdf at the lobe's peak (~1/(π α²)) approach float overflow in
// products; 1e-3 is visually a mirror already.
inline constexpr float kMinAlpha = 1e-3f;

// Finite and in the upper hemisphere (NaN fails every comparison, so it lands here too).
inline bool above(const Vec3& w) {
  return is_finite(w) && w.z >= kMinCos;
}
inline bool reflects(const Vec3& wo, const Vec3& wi) {
  return above(wo) && above(wi);
}

// Diffuse albedo stays below 1 so that a closed room of white walls still converges.
inline constexpr float kMaxDiffuseAlbedo = 0.999f;

// Per channel into [0, hi]; NaN becomes 0 so a bad parameter cannot poison a render.
inline Rgb clamp_reflectance(const Rgb& c, float hi) {
  const auto one = [hi](float x) { return x > 0.0f ? std::min(x, hi) : 0.0f; };
  return {one(c.r), one(c.g), one(c.b)};
}

inline float clamp_alpha(float roughness) {
  return roughness > kMinAlpha ? std::min(roughness, 1.0f) : kMinAlpha;
}

inline Vec3 reflect(const Vec3& wo, const Vec3& h) {
  return 2.0f * glm::dot(wo, h) * h - wo;
}

// Schlick's approximation from the reflectance at normal incidence.
inline Rgb fresnel_schlick(const Rgb& f0, float cos_theta) {
  const float m = 1.0f - std::clamp(cos_theta, 0.0f, 1.0f);
  const float m2 = m * m;
  return f0 + (Rgb(1.0f) - f0) * (m2 * m2 * m);
}

// Unpolarised Fresnel reflectance for light arriving from outside (index 1) at an interface
// of relative index eta >= 1 (no total internal reflection on this side).
inline float fresnel_dielectric(float cos_i, float eta) {
  const float ci = std::clamp(cos_i, 0.0f, 1.0f);
  const float sin2_t = (1.0f - ci * ci) / (eta * eta);
  const float ct = std::sqrt(std::max(0.0f, 1.0f - sin2_t));
  const float rs = (ci - eta * ct) / (ci + eta * ct);
  const float rp = (eta * ci - ct) / (eta * ci + ct);
  return 0.5f * (rs * rs + rp * rp);
}

// Normal distribution D(h), written without tan θ so it stays finite for any unit h.
inline float ggx_d(const Vec3& h, float alpha) {
  if (h.z <= 0.0f) return 0.0f;
  const float a2 = alpha * alpha;
  const float t = (h.x * h.x + h.y * h.y) / a2 + h.z * h.z;
  return 1.0f / (kPi * a2 * t * t);
}

// Smith Λ(w); needs w.z >= kMinCos.
inline float smith_lambda(const Vec3& w, float alpha) {
  const float a2_tan2 = alpha * alpha * (w.x * w.x + w.y * w.y) / (w.z * w.z);
  return 0.5f * (std::sqrt(1.0f + a2_tan2) - 1.0f);
}

inline float smith_g1(const Vec3& w, float alpha) {
  return 1.0f / (1.0f + smith_lambda(w, alpha));
}

// Height-correlated masking-shadowing; symmetric in (wo, wi), so the BRDF is reciprocal.
inline float smith_g2(const Vec3& wo, const Vec3& wi, float alpha) {
  return 1.0f / (1.0f + smith_lambda(wo, alpha) + smith_lambda(wi, alpha));
}

// G2 / G1(wo) without forming either: the sampling weight of a VNDF-sampled reflection, in [0, 1].
inline float smith_g2_over_g1(const Vec3& wo, const Vec3& wi, float alpha) {
  const float lo = smith_lambda(wo, alpha);
  return (1.0f + lo) / (1.0f + lo + smith_lambda(wi, alpha));
}

// A microfacet normal from the distribution of normals visible from wo (Heitz 2018,
// "Sampling the GGX Distribution of Visible Normals"). Needs above(wo).
inline Vec3 sample_visible_normal(const Vec3& wo, float alpha, const Vec2& u) {
  // Stretch to the alpha = 1 configuration, where visible normals project to a half disk.
  const Vec3 vh = glm::normalize(Vec3(alpha * wo.x, alpha * wo.y, wo.z));
  const float len2 = vh.x * vh.x + vh.y * vh.y;
  const Vec3 t1 = len2 > 0.0f ? Vec3(-vh.y, vh.x, 0.0f) / std::sqrt(len2) : Vec3(1.0f, 0.0f, 0.0f);
  const Vec3 t2 = glm::cross(vh, t1);
  const float r = std::sqrt(u.x);
  const float phi = 2.0f * kPi * u.y;
  const float p1 = r * std::cos(phi);
  const float s = 0.5f * (1.0f + vh.z);
  const float p2 = (1.0f - s) * std::sqrt(std::max(0.0f, 1.0f - p1 * p1)) + s * r * std::sin(phi);
  const Vec3 nh = p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0f, 1.0f - p1 * p1 - p2 * p2)) * vh;
  return glm::normalize(Vec3(alpha * nh.x, alpha * nh.y, std::max(0.0f, nh.z)));
}

// Solid-angle density of wi = reflect(wo, h) with h from sample_visible_normal:
// D_wo(h) / (4 wo·h) = G1(wo) D(h) / (4 wo.z). Needs above(wo).
inline float visible_reflection_pdf(const Vec3& wo, const Vec3& h, float alpha) {
  if (glm::dot(wo, h) <= 0.0f) return 0.0f;
  return smith_g1(wo, alpha) * ggx_d(h, alpha) / (4.0f * wo.z);
}

// The specular reflection term f · cos θi = F D G2 / (4 wo.z) without its Fresnel factor.
// Needs reflects(wo, wi); h = normalize(wo + wi).
inline float specular_eval_without_fresnel(const Vec3& wo, const Vec3& wi, const Vec3& h,
                                           float alpha) {
  return ggx_d(h, alpha) * smith_g2(wo, wi, alpha) / (4.0f * wo.z);
}

}  // namespace tilf::microfacet
