#include <tilf/render/renderer.hpp>

#include <tbb/blocked_range2d.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <stdexcept>

namespace tilf {

ProgressiveRender::ProgressiveRender(const RadianceEstimator& tracer, const Camera& camera,
                                     const RenderSettings& settings)
    : tracer_(tracer), camera_(camera), settings_(settings) {
  if (settings.width <= 0 || settings.height <= 0)
    throw std::invalid_argument("render: width and height must be > 0");
  sum_.assign(static_cast<std::size_t>(settings.width) * settings.height, glm::dvec3(0.0));
}

RayCounts for_each_sample(const Camera& camera, const RenderSettings& settings, int first, int spp,
                          const SampleFn& sample) {
  if (spp <= 0) return {};
  const int w = settings.width, h = settings.height;
  const float aspect = static_cast<float>(w) / static_cast<float>(h);
  const std::uint64_t seed = Rng::mix(settings.seed);
  tbb::enumerable_thread_specific<RayCounts> counts;
  const int tile = std::max(1, settings.tile);
  tbb::parallel_for(tbb::blocked_range2d<int>(0, h, tile, 0, w, tile),
                    [&](const tbb::blocked_range2d<int>& r) {
                      RayCounts& c = counts.local();
                      for (int y = r.rows().begin(); y < r.rows().end(); ++y) {
                        for (int x = r.cols().begin(); x < r.cols().end(); ++x) {
                          const std::size_t pixel = static_cast<std::size_t>(y) * w + x;
                          for (int s = first; s < first + spp; ++s) {
                            Rng rng(seed ^ Rng::mix(pixel), static_cast<std::uint64_t>(s));
                            const Vec2 jitter = rng.uniform2();
                            const Vec2 film((x + jitter.x) / w, (y + jitter.y) / h);
                            sample(pixel, camera.generate(film, aspect), rng, c);
                          }
                        }
                        if (settings.progress != nullptr)
                          settings.progress->advance(static_cast<std::uint64_t>(r.cols().size()) *
                                                     static_cast<std::uint64_t>(spp));
                      }
                    });
  RayCounts total;
  for (const RayCounts& c : counts)
    total += c;
  return total;
}

void ProgressiveRender::add_samples(int spp) {
  if (spp <= 0) return;
  counts_ += for_each_sample(camera_, settings_, samples_, spp,
                             [&](std::size_t pixel, const Ray& ray, Rng& rng, RayCounts& c) {
                               sum_[pixel] += glm::dvec3(tracer_.radiance(ray, rng, &c));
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
