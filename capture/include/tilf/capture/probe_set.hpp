#pragma once
// Probe ingestion: a probe manifest and its lat-long images (EXR or Radiance .hdr), validated as a
// whole before anything is built from them (each failure names the probe and the problem).
#include <tilf/capture/probe_manifest.hpp>
#include <tilf/render/light_probe.hpp>

#include <filesystem>
#include <vector>

namespace tilf::capture {

struct ProbeSet {
  ProbeManifest manifest;
  std::vector<LightProbe> probes;
};

// Checks: every image exists and reads, all have the manifest's size with width = 2 x height,
// every pixel is finite and non-negative, every position lies in the capture region, and the
// probes span it (at least two probes, spread over at least 40 % of each axis of the region
// that has extent). Throws std::runtime_error.
ProbeSet load_probe_set(const std::filesystem::path& manifest_path);

}  // namespace tilf::capture
