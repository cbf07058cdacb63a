#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/camera.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/renderer.hpp>

#include <cstdio>
#include <stdexcept>

namespace tilf::capture {
namespace {

// The samples `probes` probes take, for settings.progress.
void expect_samples(const ProbeSettings& settings, std::size_t probes) {
  if (settings.progress == nullptr) return;
  settings.progress->expect(probes * static_cast<std::uint64_t>(settings.width) *
                            static_cast<std::uint64_t>(settings.height) *
                            static_cast<std::uint64_t>(settings.spp));
}

}  // namespace

Image render_probe(const PathTracer& tracer, const Vec3& position, const ProbeSettings& s,
                   std::uint64_t probe_index) {
  if (s.width <= 0 || s.height <= 0 || s.width != 2 * s.height) {
    throw std::invalid_argument("probe resolution must be W x H with W = 2 H (got " +
                                std::to_string(s.width) + "x" + std::to_string(s.height) + ")");
  }
  if (s.spp <= 0) throw std::invalid_argument("probe spp must be > 0");
  RenderSettings rs;
  rs.width = s.width;
  rs.height = s.height;
  rs.seed = Rng::mix(s.seed) ^ Rng::mix(probe_index + 1);
  rs.progress = s.progress;
  return render_image(tracer, Camera::probe(position), rs, s.spp);
}

std::vector<LightProbe> render_probes(const PathTracer& tracer, std::span<const Vec3> positions,
                                      const ProbeSettings& settings) {
  std::vector<LightProbe> out;
  out.reserve(positions.size());
  expect_samples(settings, positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) {
    LightProbe p;
    p.id = static_cast<int>(i);
    p.position = positions[i];
    p.image = render_probe(tracer, positions[i], settings, i);
    out.push_back(std::move(p));
  }
  return out;
}

std::vector<Vec3> probe_grid(const Bounds3& region, const std::array<int, 3>& counts) {
  for (int c : counts) {
    if (c <= 0) throw std::invalid_argument("probe grid counts must be > 0");
  }
  if (region.empty()) throw std::invalid_argument("probe grid: empty capture region");
  std::vector<Vec3> out;
  const auto coord = [&](int axis, int i) {
    // Cell centres: each probe stands for an equal share of the region, and none sits on its
    // faces (where the ILF table lives).
    const float t = (static_cast<float>(i) + 0.5f) / static_cast<float>(counts[axis]);
    return region.lo[axis] + t * (region.hi[axis] - region.lo[axis]);
  };
  for (int k = 0; k < counts[2]; ++k) {
    for (int j = 0; j < counts[1]; ++j) {
      for (int i = 0; i < counts[0]; ++i)
        out.emplace_back(coord(0, i), coord(1, j), coord(2, k));
    }
  }
  return out;
}

ProbeManifest capture_probes(const PathTracer& tracer, const std::vector<Vec3>& positions,
                             const ProbeSettings& s, ProbeManifest manifest,
                             const std::filesystem::path& out_dir) {
  std::filesystem::create_directories(out_dir);
  manifest.probes.clear();
  expect_samples(s, positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "probe_%04zu.exr", i);
    write_exr(out_dir / name, render_probe(tracer, positions[i], s, i));
    ProbeRecord rec;
    rec.id = static_cast<int>(i);
    rec.image = name;
    rec.position = positions[i];
    rec.width = s.width;
    rec.height = s.height;
    rec.spp = s.spp;
    rec.seed = s.seed;
    manifest.probes.push_back(rec);
  }
  write_probe_manifest(out_dir / "probes.json", manifest);
  return manifest;
}

}  // namespace tilf::capture
