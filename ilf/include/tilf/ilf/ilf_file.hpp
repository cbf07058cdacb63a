#pragma once
// The ILF database on disk: a .tilf container (tilf_file.hpp) whose JSON header describes the
// layout (region, resolutions, units, scene hash) and whose sections are
//   "radiance"   f32 RGB radiance per entry (W sr^-1 m^-2),
//   "hitmap"     12-byte HitRecord per entry,
//   "lights"     the light models as JSON text,
//   "provenance" build inputs and reports as JSON text.
// Radiance is stored as float: half would halve the file at ~5e-4 relative error, below the
// noise floor, but DCP's change factors and bit-identical round trips are simpler in float.
#include <tilf/ilf/ilf.hpp>

#include <filesystem>

namespace tilf::ilf {

inline constexpr const char* kIlfFormat = "tilf-ilf";
inline constexpr int kIlfLayoutVersion = 1;

void save_ilf(const std::filesystem::path& path, const Ilf& ilf);
// Errors (missing, truncated, corrupted, wrong version, inconsistent sizes) throw
// std::runtime_error naming the file and what is wrong.
Ilf load_ilf(const std::filesystem::path& path);

nlohmann::json light_to_json(const Light& light);
Light light_from_json(const nlohmann::json& j);

}  // namespace tilf::ilf
