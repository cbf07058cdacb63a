// A material that also glows: scattering from its base, plus a uniform emitted radiance.
#include <stdexcept>

#include <tilf/render/material.hpp>

namespace tilf {
namespace {

class Emissive final : public Material {
 public:
  Emissive(MaterialPtr base, const Rgb& radiance) : base_(std::move(base)), radiance_(radiance) {}

  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2& uv) const override {
    return base_->eval(wo, wi, uv);
  }
  float pdf(const Vec3& wo, const Vec3& wi, const Vec2& uv) const override {
    return base_->pdf(wo, wi, uv);
  }
  BsdfSample sample(const Vec3& wo, const Vec2& uv, float u_lobe, const Vec2& u) const override {
    return base_->sample(wo, uv, u_lobe, u);
  }
  bool is_delta() const override { return base_->is_delta(); }
  std::optional<GlossyLobe> glossy_lobe() const override { return base_->glossy_lobe(); }
  Rgb diffuse_albedo(const Vec2& uv) const override { return base_->diffuse_albedo(uv); }
  Rgb emission(const Vec2&) const override { return radiance_; }

 private:
  MaterialPtr base_;
  Rgb radiance_;
};

}  // namespace

MaterialPtr make_emissive(MaterialPtr base, const Rgb& radiance) {
  if (!base) throw std::invalid_argument("make_emissive: no base material");
  if (!is_finite(radiance) || radiance.r < 0.0f || radiance.g < 0.0f || radiance.b < 0.0f) {
    throw std::invalid_argument("make_emissive: radiance must be finite and non-negative");
  }
  return std::make_shared<Emissive>(std::move(base), radiance);
}

}  // namespace tilf
