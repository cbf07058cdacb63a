#pragma once
// SLF stage 2a, triangulation: the point nearest a bundle of probe rays (the public
// try_triangulate_rays and triangulate_rays of slf.hpp live in slf_triangulation.cpp too).
#include <tilf/ilf/slf.hpp>

#include <optional>
#include <span>

namespace tilf::ilf::slf {

// Distance of x from the ray (o, unit d); infinite when x is behind o.
float ray_distance(const Vec3& x, const Vec3& o, const Vec3& d);

// Least squares with angular weights (1 / distance², from a first unweighted pass): each
// probe's error is angular, so a far probe's ray may miss by more metres than a near one's.
// nullopt when the rays span less than min_angle or the point is behind a probe.
std::optional<RayTriangulation> triangulate_angular(std::span<const Vec3> origins,
                                                    std::span<const Vec3> dirs, float min_angle);

// The smallest angle rays must span to fix a depth: SlfOptions::min_ray_angle, or
// min_ray_angle_pixels of the coarsest probe's pixel if that is wider.
float min_ray_angle(std::span<const LightProbe> probes, const SlfOptions& o);

}  // namespace tilf::ilf::slf
