#include <tilf/render/onb.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/sampling.hpp>

#include <algorithm>
#include <array>

#include "materials/lambert.hpp"

namespace tilf {

// A vertex's random numbers, in their order: three for light sampling (which light, the point
// on it), three for the BSDF (its lobe, its direction), then Russian roulette's. The BSDF's
// three, and the cosine-weighted direction they give, are drawn before the ray that finds the
// vertex is traced: neither depends on what it hits, so their latency (a division, a
// polynomial and a root) passes while Embree traverses; only a plain diffuse vertex uses the
// direction, the others sample from the numbers. Light sampling reads its three at the vertex,
// from where the vertex's numbers start.
struct VertexDraws {
  explicit VertexDraws(Rng& rng) : first(rng) {
    rng.skip<3>();
    draw_bsdf(rng);
  }
  // A vertex that samples no light takes the BSDF's numbers from its first three, and rng
  // goes on from there.
  void bsdf_from_first(Rng& rng) {
    rng = first;
    draw_bsdf(rng);
  }
  void draw_bsdf(Rng& rng) {
    u_lobe = rng.uniform();
    u = rng.uniform2();
    cosine_wi = sample_cosine_hemisphere(u);
  }

  Rng first;  // at the vertex's first number
  float u_lobe = 0.0f;
  Vec2 u{0.0f};
  Vec3 cosine_wi{0.0f};
};

namespace {

// Moves a surface point off the surface, to the side of the direction about to be traced.
// Forced inline, as Rng's draws: GCC would call it out of line from the large bounce.
[[gnu::always_inline]] inline Vec3 offset_origin(const Vec3& p, const Vec3& ng, const Vec3& dir,
                                                 float eps) {
  // std::max, not max_component's NaN-aware fmax: a NaN point makes a NaN ray either way,
  // which RayScene answers as a miss.
  const Vec3 a = glm::abs(p);
  const float scale = eps * (1.0f + std::max(a.x, std::max(a.y, a.z)));
  return p + (glm::dot(dir, ng) > 0.0f ? ng : -ng) * scale;
}

bool is_black(const Rgb& c) {
  return c.r <= 0.0f && c.g <= 0.0f && c.b <= 0.0f;
}

// The two BSDF types a vertex is shaded with (PathTracer::shade): any material, or a constant
// Lambertian that emits nothing, whose lobe is inlined instead of called through the vtable.
struct AnyMaterial {
  const Material& m;
  static constexpr bool kMayEmit = true;
  bool is_delta() const { return m.is_delta(); }
  Rgb emission(const Vec2& uv) const { return m.emission(uv); }
  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2& uv) const { return m.eval(wo, wi, uv); }
  float pdf(const Vec3& wo, const Vec3& wi, const Vec2& uv) const { return m.pdf(wo, wi, uv); }
  BsdfSample sample(const Vec3& wo, const Vec2& uv, const VertexDraws& d) const {
    return m.sample(wo, uv, d.u_lobe, d.u);
  }
};

struct PlainDiffuse {
  const Rgb& albedo;
  static constexpr bool kMayEmit = false;
  static bool is_delta() { return false; }
  Rgb eval(const Vec3& wo, const Vec3& wi, const Vec2&) const {
    return lambert::eval(albedo, wo, wi);
  }
  static float pdf(const Vec3& wo, const Vec3& wi, const Vec2&) { return lambert::pdf(wo, wi); }
  // Of wo only its height: in the path tracer it is a unit vector or NaN, which fails the test.
  BsdfSample sample(const Vec3& wo, const Vec2&, const VertexDraws& d) const {
    return wo.z >= microfacet::kMinCos ? lambert::sample_reflecting(albedo, d.cosine_wi)
                                       : BsdfSample{};
  }
};

}  // namespace

PathTracer::PathTracer(const RenderScene& scene, const IncidentLight& incident,
                       PathTracerOptions options)
    : scene_(scene), incident_(incident), options_(options) {
  const auto& lights = scene_.scene().lights;
  float total = 0.0f;
  for (const Light& l : lights) {
    total += std::max(0.0f, light_power(l));
    light_cdf_.push_back(total);
  }
  if (total <= 0.0f) {
    // No light emits: keep a uniform choice so that pmfs stay well defined.
    for (std::size_t i = 0; i < light_cdf_.size(); ++i)
      light_cdf_[i] = static_cast<float>(i + 1);
    total = static_cast<float>(light_cdf_.size());
  }
  for (float& c : light_cdf_)
    c /= total;
  lights_.reserve(lights.size());
  for (const Light& l : lights)
    lights_.emplace_back(l);
}

inline int PathTracer::choose_light(Rng& rng, float& pmf) const {
  if (light_cdf_.empty()) {
    pmf = 0.0f;
    return -1;
  }
  // The first light whose cumulative share exceeds u, by a scan: rooms have a few lights. With
  // one there is nothing to choose, and its number is passed over: the point on a light is
  // always a vertex's second and third (VertexDraws).
  const int last = static_cast<int>(light_cdf_.size()) - 1;
  int i = 0;
  if (last > 0) {
    const float u = rng.uniform();
    while (i < last && !(u < light_cdf_[i]))
      ++i;
  } else {
    rng.skip<1>();
  }
  pmf = light_pmf(i);
  return i;
}

inline float PathTracer::light_pmf(int i) const {
  return light_cdf_[i] - (i > 0 ? light_cdf_[i - 1] : 0.0f);
}

// Everything a path carries from one vertex to the next.
struct PathTracer::Path {
  Path(const Ray& camera_ray, const Rng& stream, PathWatch* path_watch)
      : ray(camera_ray), rng(stream), draws(rng), watch(path_watch) {}

  Ray ray;  // the next to trace
  Rng rng;
  VertexDraws draws;  // for the vertex ray finds
  PathWatch* watch;
  Rgb radiance{0.0f};
  Rgb first_surface{0.0f};  // what reached the first surface straight from an emitter
  Rgb beta{1.0f};
  bool specular = true;  // the previous vertex was the camera or a delta lobe
  float prev_pdf = 0.0f;
  Vec3 prev_p{0.0f};
  int depth = 0;
  bool done = false;
  // Next-event estimation waiting for its shadow ray: the segment, and what it adds if clear.
  bool shadow = false;
  bool shadow_at_first_surface = false;
  Vec3 shadow_from{0.0f}, shadow_to{0.0f};
  Rgb shadow_add{0.0f};
  RayCounts counts;
};

struct PathTracer::Shading {
  Vec3 ng, ns;  // both facing the viewer
  Onb frame;    // around ns
  Vec3 wo_local;
};

Rgb PathTracer::radiance(const Ray& camera_ray, Rng& rng, RayCounts* counts, PathWatch* watch,
                         Rgb* direct) const {
  Path path(camera_ray, rng, watch);
  trace(path, scene_.intersect(camera_ray));
  rng = path.rng;
  return finish(path, counts, direct);
}

void PathTracer::radiance_batch(std::span<CameraSample> samples, std::span<Rgb> out,
                                RayCounts& counts) const {
  constexpr std::size_t kStream = 256;
  std::array<Ray, kStream> rays;
  std::array<std::optional<Interaction>, kStream> hits;
  for (std::size_t start = 0; start < samples.size(); start += kStream) {
    const auto chunk = samples.subspan(start, std::min(kStream, samples.size() - start));
    for (std::size_t i = 0; i < chunk.size(); ++i)
      rays[i] = chunk[i].ray;
    // Camera rays leave one point in neighbouring directions: Embree traces them as packets.
    scene_.intersect(std::span(rays).first(chunk.size()), hits, RayScene::Coherence::Coherent);
    for (std::size_t i = 0; i < chunk.size(); ++i) {
      Path path(chunk[i].ray, chunk[i].rng, nullptr);
      trace(path, hits[i]);
      chunk[i].rng = path.rng;
      out[start + i] = finish(path, &counts, nullptr);
    }
  }
}

// Follows the path from what its camera ray reached until it ends.
// One call of scatter(), so that it is inlined here: a bounce pays no call of its own.
void PathTracer::trace(Path& path, const std::optional<Interaction>& first) const {
  const std::optional<Interaction>* hit = &first;
  std::optional<Interaction> next;
  for (;;) {
    scatter(path, *hit);
    if (path.shadow) resolve_shadow(path, scene_.occluded(path.shadow_from, path.shadow_to));
    if (path.done) return;
    path.draws = VertexDraws(path.rng);
    scene_.intersect(path.ray, next);  // built in place: no copy of the interaction
    hit = &next;
  }
}

// One vertex: what the path's ray reached, then light sampling and the next direction. The
// steps below it are inline (each is used only in this file): inlined, the
// shading frame stays in registers instead of going through memory to each step.
[[gnu::always_inline]] inline void PathTracer::scatter(
    Path& p, const std::optional<Interaction>& hit) const {
  ++p.counts.closest;
  if (!reach(p, hit)) {
    p.rng = p.draws.first;  // the path ends drawing nothing here
    p.done = true;
    return;
  }
  // Two-sided shading: both normals face the viewer.
  const Vec3 wo = -p.ray.dir;
  Vec3 ng = hit->ng, ns = hit->ns;
  if (glm::dot(ng, wo) < 0.0f) ng = -ng;
  if (glm::dot(ns, ng) < 0.0f) ns = -ns;
  const Onb frame = Onb::from_normal(ns);
  const Shading shading{ng, ns, frame, frame.to_local(wo)};
  const Material& mat = *hit->material;
  if (const auto& albedo = mat.plain_diffuse())
    shade(p, *hit, shading, PlainDiffuse{*albedo});
  else
    shade(p, *hit, shading, AnyMaterial{mat});
}

// The surface's own emission, light sampling and the next direction.
template <class Bsdf>
inline void PathTracer::shade(Path& p, const Interaction& hit, const Shading& shading,
                              const Bsdf& bsdf) const {
  if constexpr (Bsdf::kMayEmit) {
    const Rgb emitted = p.beta * bsdf.emission(hit.uv);
    p.radiance += emitted;
    if (p.depth == 0) p.first_surface += emitted;
  }
  if (!bsdf.is_delta() && options_.strategy != LightStrategy::BsdfOnly && !lights_.empty())
    sample_direct(p, hit, shading, bsdf);
  else
    p.draws.bsdf_from_first(p.rng);
  sample_next(p, hit, shading, bsdf);
}

// Where the ray ended: the incident light if it escaped; an emitter's radiance, MIS-weighted,
// if it hit one (emitters do not reflect). False when the path ends there (or at max_depth).
inline bool PathTracer::reach(Path& p, const std::optional<Interaction>& hit) const {
  if (!hit) {
    p.radiance += p.beta * incident_.radiance(p.ray);
    return false;
  }
  if (p.watch != nullptr && hit->surface >= 0 && hit->surface < p.watch->watched)
    p.watch->touched = true;
  if (hit->light < 0) return p.depth < options_.max_depth;
  const LightSampler& l = lights_[hit->light];
  const Rgb le = l.radiance(-p.ray.dir);
  Rgb add(0.0f);
  if (p.depth == 0) {
    if (options_.camera_sees_lights) add = p.beta * le;
  } else if (p.specular || options_.strategy == LightStrategy::BsdfOnly) {
    add = p.beta * le;
  } else if (options_.strategy == LightStrategy::Mis) {
    const float nee_pdf = light_pmf(hit->light) * l.pdf(p.prev_p, hit->p);
    add = p.beta * le * power_heuristic(p.prev_pdf, nee_pdf);
  }
  p.radiance += add;
  if (p.depth <= 1) p.first_surface += add;
  return false;
}

// Next-event estimation: a point on a light chosen by power; its contribution waits in the path
// for the shadow ray between them.
template <class Bsdf>
inline void PathTracer::sample_direct(Path& p, const Interaction& hit, const Shading& shading,
                                      const Bsdf& bsdf) const {
  Rng rng = p.draws.first;
  float pmf = 0.0f;
  const LightSampler& light = lights_[choose_light(rng, pmf)];
  // The point on the light is computed only where the light may reach (a spot's cone).
  if (!(pmf > 0.0f && light.may_light(hit.p))) return;
  const LightSample ls = light.sample(hit.p, rng.uniform2());
  if (!(ls.pdf > 0.0f && !is_black(ls.radiance) && glm::dot(ls.wi, shading.ng) > 0.0f)) return;
  const Vec3 wi_local = shading.frame.to_local(ls.wi);
  const Rgb f = bsdf.eval(shading.wo_local, wi_local, hit.uv);
  if (is_black(f)) return;
  ++p.counts.occlusion;
  const float light_pdf_total = pmf * ls.pdf;
  const float w =
      options_.strategy == LightStrategy::Mis
          ? power_heuristic(light_pdf_total, bsdf.pdf(shading.wo_local, wi_local, hit.uv))
          : 1.0f;
  p.shadow = true;
  p.shadow_at_first_surface = p.depth == 0;
  p.shadow_from = offset_origin(hit.p, shading.ng, ls.wi, scene_.epsilon());
  p.shadow_to = ls.point;
  p.shadow_add = p.beta * f * ls.radiance * (w / light_pdf_total);
}

inline void PathTracer::resolve_shadow(Path& p, bool blocked) const {
  p.shadow = false;
  if (blocked) {
    if (p.watch != nullptr) p.watch->touched = true;
    return;
  }
  p.radiance += p.shadow_add;
  if (p.shadow_at_first_surface) p.first_surface += p.shadow_add;
}

// BSDF sampling of the next direction, then Russian roulette.
template <class Bsdf>
inline void PathTracer::sample_next(Path& p, const Interaction& hit, const Shading& shading,
                                    const Bsdf& bsdf) const {
  const BsdfSample bs = bsdf.sample(shading.wo_local, hit.uv, p.draws);
  const Vec3 wi = bs.valid() ? shading.frame.to_world(bs.wi) : Vec3(0.0f);
  if (!bs.valid() || glm::dot(wi, shading.ng) <= 0.0f) {  // reflection only: not below the surface
    p.done = true;
    return;
  }
  p.beta *= bs.weight;
  p.specular = bs.delta;
  p.prev_pdf = bs.pdf;
  p.prev_p = hit.p;
  p.ray = Ray{offset_origin(hit.p, shading.ng, wi, scene_.epsilon()), wi};
  if (p.depth + 1 >= options_.rr_start_depth) {
    const float q = std::min(0.95f, max_component(p.beta));
    if (!(q > 0.0f) || p.rng.uniform() >= q) {
      p.done = true;
      return;
    }
    p.beta *= 1.0f / q;
  }
  ++p.depth;
}

// Drops a non-finite or negative value (counted), then reports.
Rgb PathTracer::finish(Path& p, RayCounts* counts, Rgb* direct) const {
  if (!is_finite(p.radiance) || p.radiance.r < 0.0f || p.radiance.g < 0.0f || p.radiance.b < 0.0f) {
    ++p.counts.dropped;
    p.radiance = Rgb(0.0f);
    p.first_surface = Rgb(0.0f);
  }
  if (counts != nullptr) *counts += p.counts;
  if (direct != nullptr) *direct = glm::clamp(p.first_surface, Rgb(0.0f), p.radiance);
  return p.radiance;
}

}  // namespace tilf
