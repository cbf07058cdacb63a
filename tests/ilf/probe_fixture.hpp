#pragma once
// Synthetic probes of a bundled room for the ILF accuracy tests, rendered once per process.
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/ilf/surface_atlas.hpp>
#include <tilf/render/scene_loader.hpp>

#include <filesystem>
#include <optional>
#include <vector>

namespace tilf::test {

struct RoomProbes {
  Scene scene;
  EmbreeDevice device;
  RenderScene render;
  BlackIncidentLight black;
  PathTracer tracer;
  capture::ProbeSettings settings;

  RoomProbes(const std::string& name, capture::ProbeSettings s)
      : scene(load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes" / name /
                         "scene.json")),
        render(device, scene),
        tracer(render, black),
        settings(s) {}

  LightProbe probe(const Vec3& at, std::uint64_t index, std::uint64_t seed_offset = 0) const {
    capture::ProbeSettings s = settings;
    s.seed += seed_offset;
    LightProbe p;
    p.id = static_cast<int>(index);
    p.position = at;
    p.image = capture::render_probe(tracer, at, s, index);
    return p;
  }

  std::vector<LightProbe> grid(const std::array<int, 3>& counts) const {
    std::vector<LightProbe> out;
    const auto positions = capture::probe_grid(scene.capture_region, counts);
    for (std::size_t i = 0; i < positions.size(); ++i)
      out.push_back(probe(positions[i], i));
    return out;
  }
};

// f(chart, i, j, t) for every texel t of the atlas, chart by chart, row by row.
template <class F>
void for_each_texel(const ilf::SurfaceAtlas& atlas, F&& f) {
  for (const ilf::AtlasChart& chart : atlas.charts)
    for (std::uint32_t j = 0; j < chart.nv; ++j)
      for (std::uint32_t i = 0; i < chart.nu; ++i)
        f(chart, i, j, chart.first + static_cast<std::uint64_t>(j) * chart.nu + i);
}

// The ray that reads the radiance leaving texel (i, j) of chart along the chart's modelled
// normal, from 1 cm above it; nothing where another surface lies within that centimetre (the
// texel's point lies in a corner).
inline std::optional<Ray> texel_ray(const RenderScene& rs, const ilf::AtlasChart& chart,
                                    std::uint32_t i, std::uint32_t j) {
  const Vec3 n = glm::normalize(glm::cross(chart.e1, chart.e2));
  const Ray ray{chart.texel_point(i, j) + 0.01f * n, -n, 0.0f, INFINITY};
  const auto hit = rs.intersect(ray);
  if (!hit || std::abs(hit->t - 0.01f) > 1e-3f) return std::nullopt;
  return ray;
}

// The mean of spp path-traced radiance samples along ray.
inline Rgb mean_radiance(const PathTracer& tracer, const Ray& ray, int spp, Rng& rng) {
  Rgb sum(0.0f);
  for (int s = 0; s < spp; ++s)
    sum += tracer.radiance(ray, rng);
  return sum / static_cast<float>(spp);
}

// Pixels of a lat-long image that look at a light (with a margin of two pixels) are left out:
// direct light comes from the light models, and one bright pixel would swamp every metric.
inline std::vector<bool> indirect_mask(const Scene& scene, const Vec3& at, int width, int height) {
  std::vector<bool> keep(static_cast<std::size_t>(width) * height, true);
  const float pixel = 2.0f * kPi / width;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const Vec3 d = latlong_direction(Vec2((x + 0.5f) / width, (y + 0.5f) / height));
      for (const Light& l : scene.lights) {
        const Vec3 to = l.position - at;
        const float dist = glm::length(to);
        const float size =
            l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
        const float angular = std::asin(std::min(1.0f, size / dist)) + 2.0f * pixel;
        if (glm::dot(d, to / dist) > std::cos(angular))
          keep[static_cast<std::size_t>(y) * width + x] = false;
      }
    }
  }
  return keep;
}

inline ilf::ErrorMetrics compare_masked(const Image& pred, const Image& gt,
                                        const std::vector<bool>& keep) {
  std::vector<Rgb> p, g;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    p.push_back(pred.pixels[i]);
    g.push_back(gt.pixels[i]);
  }
  return ilf::compare(p, g);
}

// Σ|p − g| / Σ g on luminance over the kept pixels (0 when the ground truth is black).
inline float relative_l1(const Image& pred, const Image& gt, const std::vector<bool>& keep) {
  double diff = 0.0, sum = 0.0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    diff += std::abs(luminance(pred.pixels[i]) - luminance(gt.pixels[i]));
    sum += luminance(gt.pixels[i]);
  }
  return sum > 0.0 ? static_cast<float>(diff / sum) : 0.0f;
}

}  // namespace tilf::test
