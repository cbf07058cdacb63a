#include <tilf/render/light.hpp>
#include <tilf/render/onb.hpp>
#include <tilf/render/sampling.hpp>

#include <algorithm>

namespace tilf {
namespace {

// Solid-angle sampling of a sphere seen from outside (pbrt's cone method). 1 - cos θmax is
// formed from sin² so that a small bulb far away keeps a finite, accurate density.
struct SphereCone {
  float one_minus_cos = 0.0f;
  float cos_max = 1.0f;
  bool outside = false;
};

SphereCone sphere_cone(const Light& l, const Vec3& ref) {
  const float d2 = glm::dot(l.position - ref, l.position - ref);
  const float r2 = l.radius * l.radius;
  SphereCone c;
  if (d2 <= r2 * (1.0f + 1e-4f)) return c;  // on or inside the bulb: no defined direction set
  const float sin2 = r2 / d2;
  c.cos_max = std::sqrt(std::max(0.0f, 1.0f - sin2));
  c.one_minus_cos = sin2 / (1.0f + c.cos_max);
  c.outside = c.one_minus_cos > 0.0f;
  return c;
}

float area_pdf_to_solid_angle(float area, const Vec3& ref, const Vec3& point, const Vec3& normal) {
  const Vec3 d = point - ref;
  const float dist2 = glm::dot(d, d);
  if (dist2 <= 0.0f) return 0.0f;
  const float cos_l = std::abs(glm::dot(normal, d)) / std::sqrt(dist2);
  if (cos_l <= 1e-7f) return 0.0f;
  return dist2 / (cos_l * area);
}

// Whether the planar emitter (spot disk, rect) sends light from point towards ref.
bool faces(const Light& l, const Vec3& ref, const Vec3& point) {
  const float side = glm::dot(ref - point, l.direction);
  return l.type == LightType::Rect && l.two_sided ? side != 0.0f : side > 0.0f;
}

Vec3 rect_bitangent(const Light& l) {
  return glm::cross(l.direction, l.tangent);
}

}  // namespace

const char* light_type_name(LightType type) {
  switch (type) {
    case LightType::Point:
      return "point";
    case LightType::Spot:
      return "spot";
    case LightType::Rect:
      return "rect";
  }
  return "point";
}

std::optional<LightType> light_type_from_name(std::string_view name) {
  for (const LightType t : {LightType::Point, LightType::Spot, LightType::Rect}) {
    if (name == light_type_name(t)) return t;
  }
  return std::nullopt;
}

float Light::emitter_area() const {
  switch (type) {
    case LightType::Point:
      return 4.0f * kPi * radius * radius;
    case LightType::Spot:
      return kPi * radius * radius;
    case LightType::Rect:
      return width * height;
  }
  return 0.0f;
}

SpotProfile::SpotProfile(const Light& l) {
  const float half = 0.5f * l.cone_angle;
  cos_outer = std::cos(half);
  cos_inner = std::cos(half * (1.0f - std::clamp(l.falloff, 0.0f, 1.0f)));
}

float SpotProfile::operator()(float cos_angle) const {
  if (cos_angle >= cos_inner) return 1.0f;
  if (cos_angle <= cos_outer) return 0.0f;
  const float x = (cos_angle - cos_outer) / (cos_inner - cos_outer);
  return x * x * (3.0f - 2.0f * x);  // smoothstep: no visible ring at the cone's edge
}

float spot_profile(const Light& l, float cos_angle) {
  return SpotProfile(l)(cos_angle);
}

LightSampler::LightSampler(const Light& l)
    : light_(l),
      emission_(l.scaled_emission()),
      disk_area_(kPi * l.radius * l.radius),
      emitter_area_(l.emitter_area()) {
  if (l.type == LightType::Spot) {
    profile_ = SpotProfile(l);
    disk_frame_ = Onb::from_normal(l.direction);
    // Margins: 1e-3 rad on the cone, 1 % on the radius; a cone wider than a hemisphere is not
    // worth bounding.
    const float half = 0.5f * l.cone_angle + 1e-3f;
    bounded_ = half < 0.5f * kPi;
    const float cos_half = std::cos(half);
    const float radius = 1.01f * l.radius;
    bound_cos2_ = cos_half * cos_half;
    bound_radius2_ = radius * radius;
    bound_offset_ = std::sin(half) * radius;
  }
}

Rgb LightSampler::radiance(const Vec3& to_viewer) const {
  const Light& l = light_;
  switch (l.type) {
    case LightType::Point:
      return emission_ / disk_area_;
    case LightType::Spot: {
      const float c = glm::dot(to_viewer, l.direction);
      if (c <= 0.0f) return Rgb(0.0f);
      return emission_ * (profile_(c) / disk_area_);
    }
    case LightType::Rect: {
      const float c = glm::dot(to_viewer, l.direction);
      return (c > 0.0f || (l.two_sided && c < 0.0f)) ? emission_ : Rgb(0.0f);
    }
  }
  return Rgb(0.0f);
}

LightSample LightSampler::sample(const Vec3& ref, const Vec2& u) const {
  if (!light_.on) return {};
  return light_.type == LightType::Point ? sample_point(ref, u) : sample_planar(ref, u);
}

LightSample LightSampler::sample_point(const Vec3& ref, const Vec2& u) const {
  const Light& l = light_;
  LightSample s;
  const SphereCone cone = sphere_cone(l, ref);
  if (!cone.outside) return s;
  const Vec3 to_c = l.position - ref;
  const float dc = glm::length(to_c);
  const Onb frame = Onb::from_normal(to_c / dc);
  const float z = 1.0f - u.x * cone.one_minus_cos;
  const float r = std::sqrt(std::max(0.0f, (1.0f - z) * (1.0f + z)));
  const float phi = 2.0f * kPi * u.y;
  s.wi = glm::normalize(frame.to_world(Vec3(r * std::cos(phi), r * std::sin(phi), z)));
  // Nearest intersection of the sampled ray with the bulb.
  const float b = glm::dot(to_c, s.wi);
  const float disc = std::max(0.0f, l.radius * l.radius - (dc * dc - b * b));
  s.distance = std::max(0.0f, b - std::sqrt(disc));
  s.point = ref + s.wi * s.distance;
  s.pdf = 1.0f / (2.0f * kPi * cone.one_minus_cos);
  s.radiance = radiance(-s.wi);
  return s;
}

// Spot disk and rect: a uniform point on the emitter, its area density turned to solid angle.
LightSample LightSampler::sample_planar(const Vec3& ref, const Vec2& u) const {
  const Light& l = light_;
  LightSample s;
  if (l.type == LightType::Spot) {
    const Vec2 d = sample_uniform_disk(u) * l.radius;
    s.point = l.position + disk_frame_.to_world(Vec3(d.x, d.y, 0.0f));
  } else {
    s.point = l.position + (u.x - 0.5f) * l.width * l.tangent +
              (u.y - 0.5f) * l.height * rect_bitangent(l);
  }
  if (!faces(l, ref, s.point)) return s;
  const Vec3 d = s.point - ref;
  s.distance = glm::length(d);
  if (!(s.distance > 0.0f)) return s;
  s.wi = d / s.distance;
  s.pdf = area_pdf_to_solid_angle(emitter_area_, ref, s.point, l.direction);
  s.radiance = s.pdf > 0.0f ? radiance(-s.wi) : Rgb(0.0f);
  return s;
}

float LightSampler::pdf(const Vec3& ref, const Vec3& hit_point) const {
  const Light& l = light_;
  if (!l.on) return 0.0f;
  if (l.type == LightType::Point) {
    const SphereCone cone = sphere_cone(l, ref);
    return cone.outside ? 1.0f / (2.0f * kPi * cone.one_minus_cos) : 0.0f;
  }
  if (!faces(l, ref, hit_point)) return 0.0f;
  return area_pdf_to_solid_angle(emitter_area_, ref, hit_point, l.direction);
}

Rgb light_radiance(const Light& l, const Vec3& point, const Vec3& to_viewer) {
  (void)point;  // every emitter is uniform over its surface
  return LightSampler(l).radiance(to_viewer);
}

LightSample sample_light(const Light& l, const Vec3& ref, const Vec2& u) {
  return LightSampler(l).sample(ref, u);
}

float light_pdf(const Light& l, const Vec3& ref, const Vec3& hit_point) {
  return LightSampler(l).pdf(ref, hit_point);
}

float light_power(const Light& l) {
  const float e = luminance(l.scaled_emission());
  switch (l.type) {
    case LightType::Point:
      return 4.0f * kPi * e;
    case LightType::Spot: {
      const float s = std::sin(0.5f * l.cone_angle);
      return kPi * s * s * e;  // cosine-weighted solid angle of the cone
    }
    case LightType::Rect:
      return kPi * l.width * l.height * e * (l.two_sided ? 2.0f : 1.0f);
  }
  return 0.0f;
}

float intersect_emitter(const Light& l, const Ray& ray) {
  const Vec3 oc = ray.origin - l.position;
  if (l.type == LightType::Point) {
    const float b = glm::dot(oc, ray.dir);
    const float c = glm::dot(oc, oc) - l.radius * l.radius;
    const float disc = b * b - c;
    if (disc < 0.0f) return INFINITY;
    const float sq = std::sqrt(disc);
    const float t = -b - sq > ray.tnear ? -b - sq : -b + sq;
    return t > ray.tnear && t < ray.tfar ? t : INFINITY;
  }
  const float denom = glm::dot(ray.dir, l.direction);
  if (std::abs(denom) < 1e-12f) return INFINITY;
  const float t = -glm::dot(oc, l.direction) / denom;
  if (!(t > ray.tnear && t < ray.tfar)) return INFINITY;
  const Vec3 q = oc + t * ray.dir;
  if (l.type == LightType::Spot) return glm::dot(q, q) <= l.radius * l.radius ? t : INFINITY;
  const bool inside = std::abs(glm::dot(q, l.tangent)) <= 0.5f * l.width &&
                      std::abs(glm::dot(q, rect_bitangent(l))) <= 0.5f * l.height;
  return inside ? t : INFINITY;
}

}  // namespace tilf
