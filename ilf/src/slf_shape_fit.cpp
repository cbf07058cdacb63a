#include "slf_shape_fit.hpp"

#include <algorithm>
#include <cmath>
#include <string>

#include "slf_math.hpp"

namespace tilf::ilf::slf {
namespace {

// Approximate centre of the smallest spherical cap holding the unit vectors u (Bădoiu-Clarkson
// iteration: step towards the farthest point by a shrinking fraction).
Vec3 enclosing_cap_centre(std::span<const Vec3> u, Vec3 c) {
  if (u.empty()) return c;
  for (int i = 1; i <= 400; ++i) {
    const Vec3* far = &u[0];
    for (const Vec3& v : u) {
      if (glm::dot(v, c) < glm::dot(*far, c)) far = &v;
    }
    const Vec3 next = c + (*far - c) / static_cast<float>(i + 1);
    if (!(glm::length(next) > 1e-6f)) break;
    c = glm::normalize(next);
  }
  return c;
}

// Brightest luminance that probe p records within `radius` of direction d (scene frame).
float max_luminance_near(const LightProbe& p, const Vec3& d, float radius) {
  const Vec3 local = glm::transpose(p.orientation) * d;
  const Vec2 uv = latlong_uv(local);
  const int w = p.image.width, h = p.image.height;
  const float theta = uv.y * kPi;
  const int y0 = std::clamp(static_cast<int>(std::floor((theta - radius) / kPi * h)), 0, h - 1);
  const int y1 = std::clamp(static_cast<int>(std::floor((theta + radius) / kPi * h)), 0, h - 1);
  const float cr = std::cos(radius);
  float best = 0.0f;
  for (int y = y0; y <= y1; ++y) {
    for (int x = 0; x < w; ++x) {
      const Vec3 pd = latlong_direction(Vec2((x + 0.5f) / w, (y + 0.5f) / h));
      if (glm::dot(pd, local) < cr) continue;
      const Rgb& c = p.image.at(x, y);
      if (is_finite(c)) best = std::max(best, luminance(glm::max(c, Rgb(0.0f))));
    }
  }
  return best;
}

// The light's blobs, in probe order, around its triangulated point.
FittedLight gather(const BlobRays& rays, const std::vector<int>& m, const RayTriangulation& t) {
  FittedLight f;
  f.ray_rms = t.rms;
  f.observations = static_cast<int>(m.size());
  for (int b : m) {
    f.probes.push_back(rays.blobs[b].probe);
    f.blobs.push_back(rays.blobs[b]);
    f.probe_positions.push_back(rays.origin(b));
  }
  f.model.position = t.point;
  return f;
}

// What the probes' lines of sight to the fitted point say before the type is known.
struct Sightlines {
  Vec3 axis{0.0f};            // light → probes, weighted by the intensity each probe saw
  bool shape_seen = false;    // most probes (at least two) resolve the emitter
  std::vector<float> radius;  // per probe, the sphere-equivalent radius
  float r_est = 0.0f;         // their median
};

Sightlines sightlines(const Light& L, std::span<const Obs> obs, int observations) {
  Sightlines s;
  // Triangulation put the point in front of every probe, so each distance is > 0.
  std::vector<float> dist;
  int resolved = 0;
  for (const Obs& ob : obs) {
    const Vec3 v = ob.probe - L.position;
    const float d = glm::length(v);
    dist.push_back(d);
    s.axis += (v / d) * (luminance(ob.blob->flux) * d * d);
    resolved += ob.blob->resolved;
  }
  s.axis = glm::length(s.axis) > 0.0f ? glm::normalize(s.axis) : Vec3(0.0f, -1.0f, 0.0f);
  s.shape_seen = resolved >= std::max<int>(2, (observations + 1) / 2);

  // Sphere-equivalent radius per probe: Ω_eff · d² = π r² (an upper bound when unresolved:
  // a sub-pixel emitter's peak pixel is only partly covered).
  for (std::size_t i = 0; i < obs.size(); ++i)
    s.radius.push_back(std::sqrt(obs[i].blob->effective_solid_angle / kPi) * dist[i]);
  s.r_est = std::max(median(s.radius), 1e-4f);
  return s;
}

// Rectangle: resolved and elongated on its own plane. Returns whether f became one.
bool fit_rect(FittedLight& f, std::span<const Obs> obs, const BlobRays& rays) {
  Light& L = f.model;
  NormalSearch ns = search_normal(obs, L.position);
  for (int round = 0; round < 2 && ns.ok; ++round) {
    const Vec3 x = planar_centre(obs, L.position, ns.normal, rays.min_angle);
    const NormalSearch next = search_normal(obs, x);
    if (!next.ok) break;
    L.position = x;
    ns = next;
  }
  if (!ns.ok) return false;
  const PlaneFit& pf = ns.fit;
  const Eigen2 e = eigen2(pf.cov);
  const float aspect = e.minor > 0.0 ? static_cast<float>(std::sqrt(e.major / e.minor)) : 1.0f;
  f.notes.push_back("plane fit: normal uncertainty " + num(glm::degrees(ns.uncertainty)) +
                    " deg, in-plane aspect " + num(aspect));
  if (!(aspect >= rays.options.rect_min_aspect)) return false;
  L.type = LightType::Rect;
  L.direction = ns.normal;
  // The plane moments' centroid is the emitter's centre; the radiance-weighted ray centroid
  // leans towards each probe's nearer (larger-looking) part.
  L.position += static_cast<float>(pf.mean.x) * pf.e1 + static_cast<float>(pf.mean.y) * pf.e2;
  rect_size_from(plane_fit(obs, L.position, L.direction), L, nullptr);
  f.type_observed = true;
  f.size_observed = true;
  f.orientation_observed = ns.uncertainty <= rays.options.rect_normal_tolerance;
  return true;
}

// The directions from the light to the probes that see it and to those that look straight at
// it and see nothing there; `mixed` counts the probes bright there without an associated blob.
struct DarkProbes {
  std::vector<Vec3> seen, dark;
  int mixed = 0;
};

DarkProbes dark_probes(const FittedLight& f, std::span<const Obs> obs, const BlobRays& rays,
                       std::span<const ProbeStats> stats, float r_est) {
  const Light& L = f.model;
  const std::span<const LightProbe> probes = rays.probes;
  DarkProbes out;
  for (const Obs& ob : obs)
    out.seen.push_back(glm::normalize(ob.probe - L.position));
  for (std::size_t k = 0; k < probes.size(); ++k) {
    if (std::find(f.probes.begin(), f.probes.end(), static_cast<int>(k)) != f.probes.end()) {
      continue;
    }
    const Vec3 v = L.position - probes[k].position;
    const float d = glm::length(v);
    if (!(d > 0.0f)) continue;
    const float px = kPi / probes[k].image.height;
    const float bright =
        max_luminance_near(probes[k], v / d, std::max(1.5f * px, 1.2f * r_est / d));
    if (bright > stats[k].threshold) {
      ++out.mixed;  // bright there but not associated (merged with another blob, partly hidden)
      continue;
    }
    out.dark.push_back(-v / d);
  }
  return out;
}

// The cone around `axis` that holds the seeing probes (seen_max) and none of the dark ones
// (dark_min): the intensity-weighted mean direction or the centre of the smallest cone holding
// every seeing probe, whichever separates them better (axis is set to it).
struct Cone {
  float seen_max = 0.0f, dark_min = kPi;
};

Cone separating_cone(const DarkProbes& p, Vec3& axis) {
  Cone best;
  const auto margin_of = [&](const Vec3& a, float& smax, float& dmin) {
    smax = 0.0f;
    dmin = kPi;
    for (const Vec3& u : p.seen)
      smax = std::max(smax, angle_between(u, a));
    for (const Vec3& u : p.dark)
      dmin = std::min(dmin, angle_between(u, a));
    return dmin - smax;
  };
  const float best_margin = margin_of(axis, best.seen_max, best.dark_min);
  const Vec3 cap = enclosing_cap_centre(p.seen, axis);
  float smax = 0.0f, dmin = kPi;
  if (margin_of(cap, smax, dmin) > best_margin) {
    axis = cap;
    best.seen_max = smax;
    best.dark_min = dmin;
  }
  return best;
}

// Probes that look straight at the fitted point and see nothing there: the light is
// directional (a spot) or occluded. Occlusion cannot be told from the probes alone, so a spot
// is declared only when one cone around the axis separates the seeing from the dark.
void fit_spot_or_point(FittedLight& f, std::span<const Obs> obs, const BlobRays& rays,
                       std::span<const ProbeStats> stats, const Sightlines& sl) {
  Light& L = f.model;
  const DarkProbes p = dark_probes(f, obs, rays, stats, sl.r_est);
  const int dark = static_cast<int>(p.dark.size());
  Vec3 axis = sl.axis;
  const Cone cone = separating_cone(p, axis);
  if (dark > 0 && cone.dark_min > cone.seen_max) {
    L.type = LightType::Spot;
    L.direction = axis;
    f.type_observed = true;
    f.orientation_observed = true;
    f.cone_half_angle_min = cone.seen_max;
    f.cone_half_angle_max = cone.dark_min;
    // Where in [seen, dark] the edge lies and how it fades is not observed.
    L.cone_angle = cone.seen_max + cone.dark_min;
    L.falloff = 0.0f;
    f.notes.push_back("spot: seen by " + std::to_string(f.observations) + " probes within " +
                      num(glm::degrees(cone.seen_max)) + " deg of the axis, dark for " +
                      std::to_string(dark) + " from " + num(glm::degrees(cone.dark_min)) + " deg");
  } else {
    // Seen alike from every probe: a sphere, a disk whose cone holds all probes or a square
    // panel would look the same, so the type is assumed, not observed.
    L.type = LightType::Point;
    L.direction = axis;
    f.notes.push_back(dark > 0 ? "point: " + std::to_string(dark) +
                                     " probes dark in its direction, not separable by a "
                                     "cone (occluded?): type not observed"
                               : "point: seen by every probe that looks its way: type "
                                 "not observed");
  }
  if (p.mixed > 0) {
    f.notes.push_back(std::to_string(p.mixed) +
                      " probes bright in its direction without an associated blob");
  }
  // Disk radius from the projected area Ω·d² = π r² cos α; sphere radius from Ω·d² = π r².
  std::vector<float> rr;
  for (std::size_t i = 0; i < obs.size(); ++i) {
    const float c =
        L.type == LightType::Spot
            ? std::max(0.2f, glm::dot(glm::normalize(obs[i].probe - L.position), L.direction))
            : 1.0f;
    rr.push_back(sl.radius[i] / std::sqrt(c));
  }
  L.radius = std::max(median(rr), 1e-4f);
  f.size_observed = sl.shape_seen;
}

}  // namespace

std::optional<FittedLight> fit_light(const BlobRays& rays, std::vector<int> m, std::size_t index,
                                     std::span<const ProbeStats> stats, SlfReport& report) {
  std::sort(m.begin(), m.end(),
            [&](int a, int b) { return rays.blobs[a].probe < rays.blobs[b].probe; });
  const auto t = rays.triangulate(m);
  if (!t) {
    report.messages.push_back("light " + std::to_string(index) +
                              ": its rays are nearly parallel: depth undetermined");
    for (int b : m)
      report.dropped.push_back(rays.blobs[b]);
    return std::nullopt;
  }
  FittedLight f = gather(rays, m, *t);
  const std::vector<Obs> obs = observations(f);
  const Sightlines sl = sightlines(f.model, obs, f.observations);
  const bool is_rect = sl.shape_seen && fit_rect(f, obs, rays);
  if (!is_rect) fit_spot_or_point(f, obs, rays, stats, sl);
  if (const auto e = fit_emission(f.model, obs)) f.model.emission = *e;
  f.notes.push_back(std::string("size ") +
                    (f.size_observed ? "measured" : "an upper bound (unresolved)"));
  return f;
}

std::optional<Rgb> fit_emission(const Light& m, std::span<const Obs> obs) {
  Rgb sum_j(0.0f);
  double sum_g = 0.0, scale = 0.0;
  for (const Obs& ob : obs) {
    const Vec3 v = ob.probe - m.position;
    const float d2 = glm::dot(v, v);
    if (!(d2 > 0.0f)) continue;
    const Vec3 u = v / std::sqrt(d2);
    double g = 1.0;  // point: a sphere's projected area is the same from everywhere
    const float c = glm::dot(u, m.direction);
    if (m.type == LightType::Spot) g = std::max(c, 0.0f) * spot_profile(m, c);
    if (m.type == LightType::Rect) {
      g = (c > 0.0f || m.two_sided) ? std::abs(c) * m.width * m.height : 0.0;
    }
    sum_j += ob.blob->flux * d2;
    sum_g += g;
    scale += m.type == LightType::Rect ? m.width * m.height : 1.0;
  }
  // The model says the probes could barely have seen it: the ratio would be noise.
  if (!(sum_g > 1e-3 * scale) || !(scale > 0.0)) return std::nullopt;
  const Rgb e = sum_j / static_cast<float>(sum_g);
  if (!is_finite(e)) return std::nullopt;
  return e;
}

}  // namespace tilf::ilf::slf
