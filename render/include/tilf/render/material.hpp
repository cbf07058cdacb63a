#pragma once
// Surface scattering behind one narrow interface. Directions are in the local shading frame
// (z = shading normal, flipped by the caller to the side of wo, so materials are two-sided)
// and both point away from the surface; wo points towards the viewer.
#include <tilf/render/image.hpp>
#include <tilf/render/math.hpp>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>

namespace tilf {

// The view-dependent part of a material as plain data (a GGX lobe), for stores that keep it
// apart from what the surface sends out alike in every direction (the ILF's surface atlas).
struct GlossyLobe {
  enum class Kind : std::uint8_t { Dielectric = 1, Conductor = 2 };
  Kind kind = Kind::Dielectric;
  float roughness = 0.1f;  // GGX alpha
  float ior = 1.5f;        // Dielectric: the coat's index
  Rgb f0{0.0f};            // Conductor: reflectance at normal incidence
};

// A direction sampled by a material; pdf 0 (the default) says the path was absorbed. Returned by
// value and laid out in 16-byte rows (wi and pdf, then weight and delta): a sample the material
// writes in whole rows is read back without a load straddling two stores, which a std::optional
// around it (built apart, then copied with its flag) did not allow on every bounce.
struct BsdfSample {
  Vec3 wi{0.0f};
  float pdf = 0.0f;  // solid-angle density; for delta lobes the probability of picking the lobe
  Rgb weight{0.0f};  // f · |cos θi| / pdf (for delta lobes: the lobe's reflectance)
  bool delta = false;
  bool valid() const { return pdf > 0.0f; }
};

class Material {
 public:
  virtual ~Material() = default;

  // f(wo, wi) · |cos θi|. Delta lobes contribute nothing here.
  virtual Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2& uv) const = 0;
  // Solid-angle density with which sample() picks wi, non-delta lobes only.
  virtual float pdf(const Vec3& wo, const Vec3& wi, const Vec2& uv) const = 0;
  // u_lobe picks a lobe where there are several; u warps within it. Not valid(): absorbed.
  virtual BsdfSample sample(const Vec3& wo, const Vec2& uv, float u_lobe, const Vec2& u) const = 0;

  // True when every lobe is a delta (perfect mirror): no light sampling pays there.
  virtual bool is_delta() const { return false; }
  // The part of the BSDF that changes with the view, where there is one that eval() shows
  // (rough lobes; a perfect mirror's delta is not).
  virtual std::optional<GlossyLobe> glossy_lobe() const { return std::nullopt; }
  // Hemispherical diffuse reflectance at uv (the Lambertian part), as the scene declares it
  // (DCP fits its own albedo from the capture instead).
  virtual Rgb diffuse_albedo(const Vec2& uv) const = 0;
  // Radiance the surface itself emits (both sides). Only BSDF-sampled paths find it: use light
  // sources for anything bright and small.
  virtual Rgb emission(const Vec2& uv) const {
    (void)uv;
    return Rgb(0.0f);
  }

  // The albedo when this is a constant Lambertian that reflects something and emits nothing,
  // as most of a room's surfaces are; empty for every other material. The path tracer shades
  // those inline, with the same functions the Lambertian answers through, instead of four
  // virtual calls a bounce.
  const std::optional<Rgb>& plain_diffuse() const { return plain_diffuse_; }

 protected:
  Material() = default;
  explicit Material(const std::optional<Rgb>& plain_diffuse) : plain_diffuse_(plain_diffuse) {}

 private:
  std::optional<Rgb> plain_diffuse_;
};

using MaterialPtr = std::shared_ptr<const Material>;

// albedo in [0, 1) per channel.
MaterialPtr make_lambertian(const Rgb& albedo);
// Albedo from a texture (linear RGB), looked up bilinearly and wrapping at uv.
MaterialPtr make_lambertian_textured(Image texture, const Rgb& tint = Rgb(1.0f));
// Rough GGX conductor with Schlick's Fresnel from the reflectance at normal incidence f0.
// roughness is GGX alpha in (0, 1]; tiny values are clamped to stay finite.
MaterialPtr make_conductor(const Rgb& f0, float roughness);
// A diffuse base under a dielectric GGX coat of index ior: Fresnel-weighted specular lobe plus
// (1 - F) times the Lambertian base, energy-bounded.
MaterialPtr make_plastic(const Rgb& diffuse, float roughness, float ior = 1.5f);
// The lobe alone: a plastic without its base, or the conductor.
MaterialPtr make_glossy_lobe(const GlossyLobe& lobe);
// Perfect specular reflection.
MaterialPtr make_mirror(const Rgb& reflectance = Rgb(1.0f));
// base, also emitting a uniform radiance (glowing walls; the white-furnace test).
MaterialPtr make_emissive(MaterialPtr base, const Rgb& radiance);

}  // namespace tilf
