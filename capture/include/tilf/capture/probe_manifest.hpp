#pragma once
// The probe manifest (probes.json): where each lat-long probe image was taken and how.
// Written by synthetic capture, or by hand for real captures; read by the ILF build.
#include <tilf/render/math.hpp>

#include <nlohmann/json.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace tilf::capture {

struct ProbeRecord {
  int id = 0;
  std::string image;  // file name relative to the manifest's folder
  // Its validity mask (8-bit gray, 255 measured, 0 masked; tilf probe unwrap writes one), or
  // empty: every pixel measured.
  std::string mask;
  Vec3 position{0.0f};
  Mat3 orientation{1.0f};  // columns: the probe's x, y, z axes in the scene frame
  int width = 0, height = 0;
  int spp = 0;  // 0 for real captures
  std::uint64_t seed = 0;
};

struct ProbeManifest {
  std::string scene;       // scene name
  std::string scene_hash;  // Scene::source_hash of the captured scene
  Bounds3 capture_region;
  nlohmann::json light_state;  // the light state the probes were taken under
  std::vector<ProbeRecord> probes;
};

void write_probe_manifest(const std::filesystem::path& path, const ProbeManifest& manifest);
// Parses the manifest; errors name the JSON field ("probes[3].position"). Image files are not
// opened here.
ProbeManifest read_probe_manifest(const std::filesystem::path& path);

}  // namespace tilf::capture
