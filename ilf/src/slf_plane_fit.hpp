#pragma once
// SLF stage 3a, plane fit: a planar emitter's normal, centre and size from the blobs of the
// probes that see it, back-projected onto candidate planes (a rectangle's shape fit).
#include <tilf/ilf/slf.hpp>

#include <span>
#include <utility>
#include <vector>

#include "slf_math.hpp"

namespace tilf::ilf::slf {

// One probe's view of a light: its blob and the probe's position.
struct Obs {
  const LightBlob* blob;
  Vec3 probe;
};
std::vector<Obs> observations(const FittedLight& f);

// Moments on a candidate emitter plane (centre x, unit normal n facing the probes) of each
// probe's blob back-projected onto it. For the true plane every probe sees the same shape, so
// the spread of the moments across probes measures how wrong n is.
struct PlaneFit {
  bool ok = false;
  double cost = 1e300;
  double area = 0.0;  // m²
  dvec2 mean{0.0};    // in-plane offset of the emitter's centre from x
  dmat2 cov{0.0};
  Vec3 e1{0.0f}, e2{0.0f};
  std::vector<std::pair<std::size_t, dvec2>> probe_means;  // (index into obs, in-plane mean)
};

PlaneFit plane_fit(std::span<const Obs> obs, const Vec3& x, const Vec3& n);

struct NormalSearch {
  bool ok = false;
  Vec3 normal{0.0f};
  float uncertainty = kPi;  // rad
  PlaneFit fit;
};

// The emitter plane's normal: a coarse search over the directions facing every probe that sees
// the light, then local refinement. Its uncertainty is the widest angle to a coarse candidate
// whose cost is within twice the best: a narrow baseline leaves a broad, flat minimum.
NormalSearch search_normal(std::span<const Obs> obs, const Vec3& x);

// Centre of a planar emitter: the rays through each probe's back-projected area centroid. For
// the true plane those centroids coincide, whereas the solid-angle centroid of a large emitter
// seen obliquely leans towards its nearer part (nearer area subtends more solid angle).
Vec3 planar_centre(std::span<const Obs> obs, Vec3 x, const Vec3& n, float min_angle);

// Width, height and tangent of a rectangle from its plane moments: the area is measured
// directly; the aspect comes from the second moments (a uniform w × h rectangle has variances
// w²/12 and h²/12 along its edges).
// fixed_tangent: the width edge to use instead of the moments' major axis.
void rect_size_from(const PlaneFit& pf, Light& m, const Vec3* fixed_tangent);

}  // namespace tilf::ilf::slf
