#pragma once
// Images from a camera through any RadianceEstimator: TBB-parallel tiles, a seeded RNG stream per
// (pixel, sample) so that the same seed gives the same image bit for bit whatever the scheduling,
// and progressive accumulation (add samples to an existing film).
#include <tilf/render/camera.hpp>
#include <tilf/render/image.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/progress.hpp>
#include <tilf/render/radiance_estimator.hpp>

#include <atomic>
#include <cstdint>
#include <functional>
#include <span>

namespace tilf {

struct RenderSettings {
  int width = 640;
  int height = 360;
  std::uint64_t seed = 1;
  int tile = 16;
  Progress* progress = nullptr;  // if set: advanced by the samples taken (the caller expects)
};

// Samples [first, first + spp) of every pixel, in parallel tiles: sample(pixel, camera_ray, rng,
// counts) once per sample, a pixel's samples in order on one thread. One seeded stream per
// (pixel, sample), so the samples are independent of scheduling and of how they were split into
// passes. Returns the rays counted; advances settings.progress.
using SampleFn =
    std::function<void(std::size_t pixel, const Ray& camera_ray, Rng& rng, RayCounts& counts)>;
RayCounts for_each_sample(const Camera& camera, const RenderSettings& settings, int first, int spp,
                          const SampleFn& sample);

// The same samples in batches: batch(samples, counts) for consecutive runs of at most
// kSampleBatch samples of one tile, ordered by row, column and sample number, each with its
// stream already past the jitter. The batches of a tile come in order on one thread.
inline constexpr std::size_t kSampleBatch = 256;
using SampleBatchFn = std::function<void(std::span<CameraSample> samples, RayCounts& counts)>;
RayCounts for_each_sample_batch(const Camera& camera, const RenderSettings& settings, int first,
                                int spp, const SampleBatchFn& batch);

class ProgressiveRender {
 public:
  ProgressiveRender(const RadianceEstimator& tracer, const Camera& camera,
                    const RenderSettings& settings);

  // Adds spp samples per pixel (samples numbered after those already taken).
  void add_samples(int spp);
  int samples() const { return samples_; }
  Image image() const;  // the mean so far
  const RayCounts& ray_counts() const { return counts_; }

 private:
  const RadianceEstimator& tracer_;
  Camera camera_;
  RenderSettings settings_;
  std::vector<glm::dvec3> sum_;
  int samples_ = 0;
  RayCounts counts_;
};

// One-shot form: spp samples per pixel.
Image render_image(const RadianceEstimator& tracer, const Camera& camera,
                   const RenderSettings& settings, int spp, RayCounts* counts = nullptr);

}  // namespace tilf
