#pragma once
// Synthetic capture: light probes path-traced through render, standing in for a camera with
// a fisheye or mirror ball. Ground truth for every accuracy measurement in tilf.
#include <tilf/capture/probe_manifest.hpp>
#include <tilf/render/image.hpp>
#include <tilf/render/light_probe.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/progress.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

namespace tilf::capture {

struct ProbeSettings {
  int width = 64;  // lat-long: width = 2 · height
  int height = 32;
  int spp = 64;
  std::uint64_t seed = 1;
  Progress* progress = nullptr;  // if set: advanced by the samples taken (render_probes expects)
};

// The lat-long probe at position (scene-frame orientation). probe_index decorrelates the
// noise of probes in one capture while keeping each reproducible.
Image render_probe(const PathTracer& tracer, const Vec3& position, const ProbeSettings& settings,
                   std::uint64_t probe_index = 0);

// Probes (ids 0, 1, ...) rendered at each position, in memory.
std::vector<LightProbe> render_probes(const PathTracer& tracer, std::span<const Vec3> positions,
                                      const ProbeSettings& settings);

// nx · ny · nz positions at the centres of a regular grid of cells filling the region, x fastest.
std::vector<Vec3> probe_grid(const Bounds3& region, const std::array<int, 3>& counts);

// Renders a probe at each position into out_dir (probe_NNNN.exr) and writes out_dir/probes.json.
// manifest_base carries the scene name, hash, region and light state; its probes are replaced.
ProbeManifest capture_probes(const PathTracer& tracer, const std::vector<Vec3>& positions,
                             const ProbeSettings& settings, ProbeManifest manifest_base,
                             const std::filesystem::path& out_dir);

}  // namespace tilf::capture
