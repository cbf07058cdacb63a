#pragma once
// What ProgressiveRender asks of a renderer: the radiance arriving along one camera ray, from
// one seeded random stream. The reference PathTracer and the ILF-lit ObjectRenderer both are.
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>
#include <tilf/render/rng.hpp>

#include <cstdint>

namespace tilf {

struct RayCounts {
  std::uint64_t closest = 0;
  std::uint64_t occlusion = 0;
  std::uint64_t dropped = 0;  // path samples that went non-finite and were discarded
  RayCounts& operator+=(const RayCounts& o) {
    closest += o.closest;
    occlusion += o.occlusion;
    dropped += o.dropped;
    return *this;
  }
};

class RadianceEstimator {
 public:
  virtual ~RadianceEstimator() = default;
  // Radiance arriving at ray.origin along -ray.dir; finite. counts, if given, is incremented.
  virtual Rgb radiance(const Ray& ray, Rng& rng, RayCounts* counts = nullptr) const = 0;
};

}  // namespace tilf
