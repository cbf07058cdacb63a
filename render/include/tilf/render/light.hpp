#pragma once
// Light sources as plain data, each with a physical emitter that rays can hit (so probes see
// it) and that next-event estimation samples:
//   point: a sphere of `radius`, uniform radiance; intensity I (W/sr) = L · π r²,
//   spot:  a one-sided disk of `radius` facing `direction`; on-axis intensity I = L · π r²,
//          radiance falls to zero at half the `cone_angle` over the outer `falloff` fraction,
//   rect:  a width × height rectangle facing `direction` (one- or two-sided), radiance L.
// Emission = base emission (scene) × state intensity × state colour, zero when off.
#include <tilf/render/math.hpp>
#include <tilf/render/onb.hpp>
#include <tilf/render/ray.hpp>

#include <optional>
#include <string>
#include <string_view>

namespace tilf {

enum class LightType { Point, Spot, Rect };

// "point", "spot", "rect": the names used in scene files, ILF databases and reports.
const char* light_type_name(LightType type);
std::optional<LightType> light_type_from_name(std::string_view name);

struct Light {
  std::string id;
  LightType type = LightType::Point;
  Vec3 position{0.0f};                     // centre of the emitter
  Vec3 direction{0.0f, -1.0f, 0.0f};       // unit; spot axis, rect normal
  Vec3 tangent{1.0f, 0.0f, 0.0f};          // rect: unit direction of the width edge (⊥ direction)
  Rgb emission{1.0f};                      // point/spot: intensity (W/sr); rect: radiance
  float radius = 0.05f;                    // point/spot emitter size (m), > 0
  float cone_angle = glm::radians(60.0f);  // spot: full angle (radians)
  float falloff = 0.1f;                    // spot: fraction of the half-angle that fades
  float width = 1.0f, height = 1.0f;       // rect size (m)
  bool two_sided = false;                  // rect
  // Light state (DESIGN.md light-state JSON); the scene declares the base values above.
  float intensity = 1.0f;
  Rgb color{1.0f};
  bool on = true;

  Rgb scaled_emission() const { return on ? emission * intensity * color : Rgb(0.0f); }
  float emitter_area() const;  // m² of the emitting surface
};

struct LightSample {
  Vec3 point{0.0f};  // on the emitter
  Vec3 wi{0.0f};     // unit, from the reference point towards `point`
  float distance = 0.0f;
  Rgb radiance{0.0f};  // emitted towards the reference point
  float pdf = 0.0f;    // solid angle at the reference point; 0: no contribution
};

// Spot profile in [0,1] for the angle whose cosine with the axis is cos_angle.
float spot_profile(const Light& light, float cos_angle);
// The same with the cone's two cosines computed once, for loops over many points.
struct SpotProfile {
  SpotProfile() = default;  // no cone: every cosine is inside
  explicit SpotProfile(const Light& light);
  float operator()(float cos_angle) const;
  float cos_outer = -1.0f, cos_inner = -1.0f;
};

// One light prepared for many queries: what sampling and emission derive from it on every call
// (the spot cone's cosines, the disk's frame, the emitter's area and radiance scale) computed
// once. The free functions below answer through it, so both give the same numbers bit for bit.
// The Light must outlive it.
class LightSampler {
 public:
  explicit LightSampler(const Light& light);
  const Light& light() const { return light_; }
  // False only where sample() cannot give any radiance: a spot seen from outside its cone
  // widened by the disk's angular radius (with a margin far above float rounding). Light
  // sampling skips its work there.
  bool may_light(const Vec3& ref) const;
  // Samples a direction from ref towards the emitter.
  LightSample sample(const Vec3& ref, const Vec2& u) const;
  // Density sample() gives to the direction from ref to hit_point on the emitter.
  float pdf(const Vec3& ref, const Vec3& hit_point) const;
  // Radiance leaving the emitter at a point towards to_viewer (unit, away from it).
  Rgb radiance(const Vec3& to_viewer) const;

 private:
  LightSample sample_point(const Vec3& ref, const Vec2& u) const;
  LightSample sample_planar(const Vec3& ref, const Vec2& u) const;

  const Light& light_;
  Rgb emission_;               // scaled_emission()
  float disk_area_ = 0.0f;     // point/spot: π r², the radiance scale
  float emitter_area_ = 0.0f;  // emitter_area()
  SpotProfile profile_;
  Onb disk_frame_{};  // spot: around the axis
  // may_light's bound for a spot, from the cone's half-angle α and the disk's radius R, both
  // widened: cos² α, R² and sin α · R.
  bool bounded_ = false;
  float bound_cos2_ = 1.0f, bound_radius2_ = 0.0f, bound_offset_ = 0.0f;
};

// Inline: light sampling asks it at every bounce, and for a spot it is mostly false.
inline bool LightSampler::may_light(const Vec3& ref) const {
  if (!bounded_) return true;
  // A disk point q within R of the centre c sees ref at an angle to the axis of at least
  // angle(ref − c) − β with sin β = R / d, d = |ref − c|; ref is lit only if that is within the
  // cone's half-angle α: v·axis + sin α R ≥ cos α √(d² − R²). Both sides squared where the left
  // is not negative (α < π/2, so the right never is).
  const Vec3 v = ref - light_.position;
  const float d2 = glm::dot(v, v);
  if (!(d2 > bound_radius2_)) return true;
  const float lhs = glm::dot(v, light_.direction) + bound_offset_;
  return lhs >= 0.0f && lhs * lhs >= bound_cos2_ * (d2 - bound_radius2_);
}

// Samples a direction from ref towards the light's emitter.
LightSample sample_light(const Light& light, const Vec3& ref, const Vec2& u);
// Density sample_light would give to direction wi from ref, when the ray ref + t·wi hits the
// emitter at hit_point (BSDF-sampled paths, for MIS).
float light_pdf(const Light& light, const Vec3& ref, const Vec3& hit_point);
// Radiance leaving the emitter at point towards direction to_viewer (unit, away from it).
Rgb light_radiance(const Light& light, const Vec3& point, const Vec3& to_viewer);
// Total emitted power (W), used to choose lights for sampling.
float light_power(const Light& light);
// Distance along the ray to the light's emitter (sphere, disk or rectangle), INFINITY if missed.
float intersect_emitter(const Light& light, const Ray& ray);

}  // namespace tilf
