#pragma once
// What ProgressiveRender asks of a renderer: the radiance arriving along one camera ray, from
// one seeded random stream. The reference PathTracer and the ILF-lit ObjectRenderer both are.
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>
#include <tilf/render/rng.hpp>

#include <cstddef>
#include <cstdint>
#include <span>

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

// One sample of a film: the camera ray, its own random stream, and the pixel it adds to.
struct CameraSample {
  // A constructor, so that a batch can emplace_back() one in place (clang 14, the ASan build's
  // compiler, has no parenthesised initialisation of aggregates).
  CameraSample(const Ray& camera_ray, const Rng& stream, std::size_t film_pixel = 0)
      : ray(camera_ray), rng(stream), pixel(film_pixel) {}
  Ray ray;
  Rng rng;
  std::size_t pixel;
};

class RadianceEstimator {
 public:
  virtual ~RadianceEstimator() = default;
  // Radiance arriving at ray.origin along -ray.dir; finite. counts, if given, is incremented.
  virtual Rgb radiance(const Ray& ray, Rng& rng, RayCounts* counts = nullptr) const = 0;
  // radiance() for every sample of a batch, out[i] for samples[i] from samples[i].rng: the
  // same values. This one takes them one by one; a tracer may advance them together.
  virtual void radiance_batch(std::span<CameraSample> samples, std::span<Rgb> out,
                              RayCounts& counts) const {
    for (std::size_t i = 0; i < samples.size(); ++i)
      out[i] = radiance(samples[i].ray, samples[i].rng, &counts);
  }
};

}  // namespace tilf
