#include "slf_triangulation.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "slf_math.hpp"

namespace tilf::ilf {
namespace slf {

float ray_distance(const Vec3& x, const Vec3& o, const Vec3& d) {
  const Vec3 v = x - o;
  const float t = glm::dot(v, d);
  if (!(t > 0.0f)) return kInf;  // behind the probe: not a ray to this point
  return glm::length(v - t * d);
}

std::optional<RayTriangulation> triangulate_angular(std::span<const Vec3> origins,
                                                    std::span<const Vec3> dirs, float min_angle) {
  auto t = try_triangulate_rays(origins, dirs, min_angle);
  if (!t) return t;
  std::vector<float> w(origins.size());
  for (std::size_t i = 0; i < origins.size(); ++i) {
    const float d2 = glm::dot(t->point - origins[i], t->point - origins[i]);
    w[i] = 1.0f / std::max(d2, 1e-4f);
  }
  auto t2 = try_triangulate_rays(origins, dirs, min_angle, w);
  if (!t2) return t;
  for (std::size_t i = 0; i < origins.size(); ++i) {
    if (!(glm::dot(t2->point - origins[i], dirs[i]) > 0.0f)) return std::nullopt;
  }
  return t2;
}

float min_ray_angle(std::span<const LightProbe> probes, const SlfOptions& o) {
  // Rays spreading less than about a pixel cannot fix a depth: centroid errors are a fraction
  // of a pixel, so the triangulated depth would be mostly noise.
  float coarsest = 0.0f;
  for (const LightProbe& p : probes)
    coarsest = std::max(coarsest, kPi / static_cast<float>(p.image.height));
  return std::min(std::max(o.min_ray_angle, o.min_ray_angle_pixels * coarsest), 0.49f * kPi);
}

}  // namespace slf

std::optional<RayTriangulation> try_triangulate_rays(std::span<const Vec3> origins,
                                                     std::span<const Vec3> dirs,
                                                     float min_ray_angle,
                                                     std::span<const float> weights) {
  if (origins.size() != dirs.size() || (!weights.empty() && weights.size() != dirs.size())) {
    throw std::invalid_argument("triangulate_rays: " + std::to_string(origins.size()) +
                                " origins, " + std::to_string(dirs.size()) + " directions, " +
                                std::to_string(weights.size()) + " weights");
  }
  if (origins.size() < 2) return std::nullopt;
  glm::dmat3 a(0.0);
  glm::dvec3 b(0.0);
  double wsum = 0.0;
  std::vector<glm::dvec3> unit(dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    if (!is_finite(origins[i]) || !is_finite(dirs[i])) return std::nullopt;
    const glm::dvec3 d(dirs[i]);
    const double len = glm::length(d);
    if (!(len > 0.0)) return std::nullopt;
    unit[i] = d / len;
    const double wt = weights.empty() ? 1.0 : weights[i];
    if (!(wt >= 0.0) || !std::isfinite(wt)) return std::nullopt;
    // Distance² of x from the ray = |(I - d dᵀ)(x - o)|²; summing gives normal equations.
    const glm::dmat3 p = glm::dmat3(1.0) - glm::outerProduct(unit[i], unit[i]);
    a += wt * p;
    b += wt * (p * glm::dvec3(origins[i]));
    wsum += wt;
  }
  if (!(wsum > 0.0)) return std::nullopt;
  // For two rays at angle θ the smallest eigenvalue of the mean projector is sin²(θ/2).
  const double s = std::sin(0.5 * static_cast<double>(min_ray_angle));
  if (!(slf::smallest_eigenvalue(a / wsum) >= s * s)) return std::nullopt;
  const glm::dvec3 x = glm::inverse(a) * b;
  double sq = 0.0;
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const glm::dvec3 v = x - glm::dvec3(origins[i]);
    const glm::dvec3 perp = v - glm::dot(v, unit[i]) * unit[i];
    sq += glm::dot(perp, perp);
  }
  RayTriangulation t;
  t.point = Vec3(x);
  t.rms = static_cast<float>(std::sqrt(sq / dirs.size()));
  if (!is_finite(t.point) || !std::isfinite(t.rms)) return std::nullopt;
  return t;
}

Vec3 triangulate_rays(std::span<const Vec3> origins, std::span<const Vec3> dirs) {
  if (origins.size() != dirs.size()) {
    throw std::invalid_argument("triangulate_rays: " + std::to_string(origins.size()) +
                                " origins but " + std::to_string(dirs.size()) + " directions");
  }
  if (origins.size() < 2) {
    throw std::invalid_argument("triangulate_rays: need at least 2 rays (got " +
                                std::to_string(origins.size()) + ")");
  }
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    if (!is_finite(origins[i]) || !is_finite(dirs[i]) || !(glm::length(dirs[i]) > 0.0f)) {
      throw std::invalid_argument("triangulate_rays: ray " + std::to_string(i) +
                                  " is not finite or has a zero direction");
    }
  }
  const auto t = try_triangulate_rays(origins, dirs);
  if (!t) {
    throw std::invalid_argument(
        "triangulate_rays: rays nearly parallel (directions span < 0.5 deg): depth undetermined");
  }
  return t->point;
}

}  // namespace tilf::ilf
