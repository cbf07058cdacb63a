#include "microfacet.hpp"

#include <tilf/render/material.hpp>

namespace tilf {
namespace {

// Perfect specular reflection: a single delta lobe, so eval and pdf are zero everywhere and
// only sample() carries light.
class Mirror final : public Material {
 public:
  explicit Mirror(const Rgb& reflectance)
      : reflectance_(microfacet::clamp_reflectance(reflectance, 1.0f)) {}

  Rgb eval(const Vec3&, const Vec3&, const Vec2&) const override { return Rgb(0.0f); }
  float pdf(const Vec3&, const Vec3&, const Vec2&) const override { return 0.0f; }

  BsdfSample sample(const Vec3& wo, const Vec2&, float, const Vec2&) const override {
    if (!microfacet::above(wo) || !(max_component(reflectance_) > 0.0f)) return {};
    return BsdfSample{Vec3(-wo.x, -wo.y, wo.z), 1.0f, reflectance_, true};
  }

  bool is_delta() const override { return true; }
  Rgb diffuse_albedo(const Vec2&) const override { return Rgb(0.0f); }

 private:
  Rgb reflectance_;
};

}  // namespace

MaterialPtr make_mirror(const Rgb& reflectance) {
  return std::make_shared<Mirror>(reflectance);
}

}  // namespace tilf
