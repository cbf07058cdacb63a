#include <cmath>
#include <utility>

#include "lambert.hpp"
#include "microfacet.hpp"

#include <tilf/render/material.hpp>
#include <tilf/render/sampling.hpp>

namespace tilf {
namespace {

class Lambertian final : public Material {
 public:
  explicit Lambertian(const Rgb& albedo)
      : Material(plain_diffuse_of(clamped(albedo))), albedo_(clamped(albedo)) {}

  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    return lambert::eval(albedo_, wo, wi);
  }
  float pdf(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    return lambert::pdf(wo, wi);
  }
  BsdfSample sample(const Vec3& wo, const Vec2&, float, const Vec2& u) const override {
    return lambert::sample(albedo_, wo, u);
  }
  Rgb diffuse_albedo(const Vec2&) const override { return albedo_; }

 private:
  static Rgb clamped(const Rgb& albedo) {
    return microfacet::clamp_reflectance(albedo, microfacet::kMaxDiffuseAlbedo);
  }
  // Plain diffuse only when it reflects something: the path tracer's inline lobe skips the
  // check that a black albedo absorbs everything.
  static std::optional<Rgb> plain_diffuse_of(const Rgb& albedo) {
    if (max_component(albedo) > 0.0f) return albedo;
    return std::nullopt;
  }

  Rgb albedo_;
};

// Texture coordinates follow OBJ: u to the right, v up, so v = 0 is the image's bottom row
// (Image stores rows from the top). Texel (x, y) has its centre at
// u = (x + 0.5) / W, v = 1 - (y + 0.5) / H; lookups wrap in both directions.
class TexturedLambertian final : public Material {
 public:
  TexturedLambertian(Image texture, const Rgb& tint) : texture_(std::move(texture)), tint_(tint) {}

  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2& uv) const override {
    return lambert::eval(albedo(uv), wo, wi);
  }
  float pdf(const Vec3& wo, const Vec3& wi, const Vec2&) const override {
    return lambert::pdf(wo, wi);
  }
  BsdfSample sample(const Vec3& wo, const Vec2& uv, float, const Vec2& u) const override {
    return lambert::sample(albedo(uv), wo, u);
  }
  Rgb diffuse_albedo(const Vec2& uv) const override { return albedo(uv); }

 private:
  Rgb albedo(const Vec2& uv) const {
    return microfacet::clamp_reflectance(tint_ * lookup(uv), microfacet::kMaxDiffuseAlbedo);
  }

  Rgb lookup(const Vec2& uv) const {
    const int w = texture_.width;
    const int h = texture_.height;
    if (w <= 0 || h <= 0 || texture_.size() != static_cast<std::size_t>(w) * h) return Rgb(1.0f);
    // Wrap into [0, 1) before scaling so huge coordinates cannot overflow the int conversion;
    // a non-finite coordinate reads texel 0.
    const auto wrap01 = [](float t) { return std::isfinite(t) ? t - std::floor(t) : 0.0f; };
    const float x = wrap01(uv.x) * static_cast<float>(w) - 0.5f;
    const float y = (1.0f - wrap01(uv.y)) * static_cast<float>(h) - 0.5f;
    const float x0f = std::floor(x);
    const float y0f = std::floor(y);
    const float fx = x - x0f;
    const float fy = y - y0f;
    const auto wrap = [](int i, int n) { return ((i % n) + n) % n; };
    const int x0 = wrap(static_cast<int>(x0f), w);
    const int x1 = wrap(x0 + 1, w);
    const int y0 = wrap(static_cast<int>(y0f), h);
    const int y1 = wrap(y0 + 1, h);
    const Rgb top = (1.0f - fx) * texture_.at(x0, y0) + fx * texture_.at(x1, y0);
    const Rgb bottom = (1.0f - fx) * texture_.at(x0, y1) + fx * texture_.at(x1, y1);
    return (1.0f - fy) * top + fy * bottom;
  }

  Image texture_;
  Rgb tint_;
};

}  // namespace

MaterialPtr make_lambertian(const Rgb& albedo) {
  return std::make_shared<Lambertian>(albedo);
}

MaterialPtr make_lambertian_textured(Image texture, const Rgb& tint) {
  return std::make_shared<TexturedLambertian>(std::move(texture), tint);
}

}  // namespace tilf
