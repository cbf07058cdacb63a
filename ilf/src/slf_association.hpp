#pragma once
// SLF stage 2, association: which blobs of different probes are images of one light. Greedy
// hypotheses from pairs of rays, then refinement: re-triangulate, give every blob to the light
// whose point its ray passes nearest (one blob per probe and light), merge lights that
// converged, until nothing changes.
#include <tilf/ilf/slf.hpp>

#include <optional>
#include <span>
#include <vector>

namespace tilf::ilf::slf {

// The blobs of every probe as rays from their probes, with the tolerance within which a ray
// supports a point.
struct BlobRays {
  std::span<const LightProbe> probes;
  std::span<const LightBlob> blobs;
  const SlfOptions& options;
  float min_angle;  // rad, min_ray_angle(probes, options)

  int size() const { return static_cast<int>(blobs.size()); }
  Vec3 origin(int b) const { return probes[blobs[b].probe].position; }
  // How far (m) blob b's ray may pass from x and still support it.
  float tol(const Vec3& x, int b) const;
  // Normalised miss distance of blob b's ray from x (> 1: does not support x).
  float miss(const Vec3& x, int b) const;
  std::optional<RayTriangulation> triangulate(const std::vector<int>& members) const;
};

// Per light, the indices of its blobs (one per probe; lights that did not survive are empty).
// Blobs no light holds go to report.dropped with a message.
std::vector<std::vector<int>> associate(const BlobRays& rays, SlfReport& report);

}  // namespace tilf::ilf::slf
