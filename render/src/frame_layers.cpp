#include <tilf/render/frame_layers.hpp>

#include <stdexcept>
#include <string>

namespace tilf {

ProgressiveLayers::ProgressiveLayers(const ObjectRenderer& renderer, const Camera& camera,
                                     const RenderSettings& settings)
    : renderer_(renderer), camera_(camera), settings_(settings) {
  if (settings.width <= 0 || settings.height <= 0)
    throw std::invalid_argument("render: width and height must be > 0");
  sums_.resize(static_cast<std::size_t>(settings.width) * settings.height);
}

void ProgressiveLayers::add_samples(int spp) {
  if (spp <= 0) return;
  counts_ += for_each_sample(camera_, settings_, samples_, spp,
                             [&](std::size_t pixel, const Ray& ray, Rng& rng, RayCounts& c) {
                               const ViewSample s = renderer_.sample(ray, rng, &c);
                               Sums& sum = sums_[pixel];
                               sum.frame += glm::dvec3(s.value);
                               if (s.kind == ViewKind::Object) {
                                 sum.objects += glm::dvec3(s.value);
                                 sum.direct += glm::dvec3(s.direct);
                                 sum.covered += 1.0;
                               } else {
                                 sum.shown += glm::dvec3(s.value);
                                 sum.room += glm::dvec3(s.room);
                               }
                             });
  samples_ += spp;
}

FrameLayers ProgressiveLayers::layers() const {
  const int w = settings_.width, h = settings_.height;
  FrameLayers out;
  out.frame = out.objects = out.direct = out.indirect = out.difference = Image(w, h);
  out.matte = Image(w, h, Rgb(1.0f));
  out.alpha.assign(sums_.size(), 0.0f);
  if (samples_ == 0) return out;
  const double inv = 1.0 / samples_;
  for (std::size_t i = 0; i < sums_.size(); ++i) {
    const Sums& s = sums_[i];
    out.frame.pixels[i] = Rgb(s.frame * inv);
    out.objects.pixels[i] = Rgb(s.objects * inv);
    out.direct.pixels[i] = Rgb(s.direct * inv);
    out.indirect.pixels[i] = Rgb(glm::max(s.objects - s.direct, glm::dvec3(0.0)) * inv);
    out.difference.pixels[i] = Rgb((s.shown - s.room) * inv);
    out.alpha[i] = static_cast<float>(s.covered * inv);
    for (int k = 0; k < 3; ++k)
      if (s.room[k] > 0.0) out.matte.pixels[i][k] = static_cast<float>(s.shown[k] / s.room[k]);
  }
  return out;
}

Image composite_over(const FrameLayers& layers, const Image& background) {
  if (background.width != layers.width() || background.height != layers.height()) {
    throw std::invalid_argument("composite: the background is " + std::to_string(background.width) +
                                "x" + std::to_string(background.height) + ", the frame " +
                                std::to_string(layers.width()) + "x" +
                                std::to_string(layers.height()));
  }
  Image out(layers.width(), layers.height());
  for (std::size_t i = 0; i < out.size(); ++i)
    out.pixels[i] = layers.objects.pixels[i] +
                    (1.0f - layers.alpha[i]) * layers.matte.pixels[i] * background.pixels[i];
  return out;
}

namespace {

void add_rgb(std::vector<ExrChannel>& out, const std::string& prefix, const Image& image) {
  static constexpr const char* kNames[3] = {"R", "G", "B"};
  for (int k = 0; k < 3; ++k) {
    ExrChannel c;
    c.name = prefix.empty() ? std::string(kNames[k]) : prefix + "." + kNames[k];
    c.values.reserve(image.size());
    for (const Rgb& p : image.pixels)
      c.values.push_back(p[k]);
    out.push_back(std::move(c));
  }
}

}  // namespace

std::vector<ExrChannel> exr_channels(const FrameLayers& layers, const Image* composite) {
  std::vector<ExrChannel> out;
  add_rgb(out, "", layers.objects);
  out.push_back({"A", layers.alpha});
  add_rgb(out, "matte", layers.matte);
  add_rgb(out, "direct", layers.direct);
  add_rgb(out, "indirect", layers.indirect);
  add_rgb(out, "difference", layers.difference);
  add_rgb(out, "frame", layers.frame);
  if (composite != nullptr) add_rgb(out, "composite", *composite);
  return out;
}

}  // namespace tilf
