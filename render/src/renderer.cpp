#include <tilf/render/renderer.hpp>

#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <array>
#include <stdexcept>
#include <vector>

namespace tilf {

ProgressiveRender::ProgressiveRender(const RadianceEstimator& tracer, const Camera& camera,
                                     const RenderSettings& settings)
    : tracer_(tracer), camera_(camera), settings_(settings) {
  if (settings.width <= 0 || settings.height <= 0)
    throw std::invalid_argument("render: width and height must be > 0");
  sum_.assign(static_cast<std::size_t>(settings.width) * settings.height, glm::dvec3(0.0));
}

RayCounts for_each_sample_batch(const Camera& camera, const RenderSettings& settings, int first,
                                int spp, const SampleBatchFn& batch) {
  if (spp <= 0) return {};
  const int w = settings.width, h = settings.height;
  const FilmRays film_rays(camera, static_cast<float>(w) / static_cast<float>(h));
  const std::uint64_t seed = Rng::mix(settings.seed);
  tbb::enumerable_thread_specific<RayCounts> counts;
  const int tile = std::max(1, settings.tile);
  // Built in place: a sample copied in from a temporary would be read back with loads wider
  // than the stores that had just written it.
  const auto add_sample = [&](int x, int y, int s, std::vector<CameraSample>& samples) {
    const std::size_t pixel = static_cast<std::size_t>(y) * w + x;
    Rng rng(seed ^ Rng::mix(pixel), static_cast<std::uint64_t>(s));
    const Vec2 jitter = rng.uniform2();
    const Vec2 film((x + jitter.x) / w, (y + jitter.y) / h);
    samples.emplace_back(film_rays(film), rng, pixel);
  };
  tbb::parallel_for(
      tbb::blocked_range2d<int>(0, h, tile, 0, w, tile), [&](const tbb::blocked_range2d<int>& r) {
        RayCounts& c = counts.local();
        std::vector<CameraSample> samples;
        samples.reserve(kSampleBatch);
        const auto flush = [&] {
          batch(samples, c);
          samples.clear();
        };
        for (int y = r.rows().begin(); y < r.rows().end(); ++y) {
          for (int x = r.cols().begin(); x < r.cols().end(); ++x) {
            for (int s = first; s < first + spp; ++s) {
              add_sample(x, y, s, samples);
              if (samples.size() == kSampleBatch) flush();
            }
          }
        }
        if (!samples.empty()) flush();
        if (settings.progress != nullptr)
          settings.progress->advance(static_cast<std::uint64_t>(r.rows().size()) * r.cols().size() *
                                     static_cast<std::uint64_t>(spp));
      });
  RayCounts total;
  for (const RayCounts& c : counts)
    total += c;
  return total;
}

RayCounts for_each_sample(const Camera& camera, const RenderSettings& settings, int first, int spp,
                          const SampleFn& sample) {
  return for_each_sample_batch(camera, settings, first, spp,
                               [&](std::span<CameraSample> batch, RayCounts& c) {
                                 for (CameraSample& s : batch)
                                   sample(s.pixel, s.ray, s.rng, c);
                               });
}

void ProgressiveRender::add_samples(int spp) {
  if (spp <= 0) return;
  counts_ += for_each_sample_batch(camera_, settings_, samples_, spp,
                                   [&](std::span<CameraSample> batch, RayCounts& c) {
                                     std::array<Rgb, kSampleBatch> out;
                                     tracer_.radiance_batch(batch, out, c);
                                     for (std::size_t i = 0; i < batch.size(); ++i)
                                       sum_[batch[i].pixel] += glm::dvec3(out[i]);
                                   });
  samples_ += spp;
}

Image ProgressiveRender::image() const {
  Image img(settings_.width, settings_.height);
  if (samples_ == 0) return img;
  const double inv = 1.0 / samples_;
  for (std::size_t i = 0; i < sum_.size(); ++i)
    img.pixels[i] = Rgb(sum_[i] * inv);
  return img;
}

Image render_image(const RadianceEstimator& tracer, const Camera& camera,
                   const RenderSettings& settings, int spp, RayCounts* counts) {
  ProgressiveRender render(tracer, camera, settings);
  render.add_samples(spp);
  if (counts != nullptr) *counts += render.ray_counts();
  return render.image();
}

}  // namespace tilf
