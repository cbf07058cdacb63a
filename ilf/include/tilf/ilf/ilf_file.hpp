#pragma once
// The ILF database on disk: a .tilf container (tilf_file.hpp) whose JSON header describes the
// layout (region, resolutions, units, scene hash, "representation": "table" or "atlas") and
// whose sections are, for a table,
//   "radiance"   f32 RGB radiance per entry (W sr^-1 m^-2),
//   "hitmap"     12-byte HitRecord per entry,
// for an atlas (surface_atlas.hpp),
//   "atlas_charts"    72-byte AtlasChart per chart,
//   "atlas_radiance"  f32 RGB per texel, "atlas_deviation" f32 per texel,
//   "atlas_views"     u8 per texel, "atlas_flags" u8 per texel,
//   "atlas_distant"   f32 RGB lat-long map (header "distant": [width, height]),
// and for both
//   "lights"     the light models as JSON text,
//   "provenance" build inputs and reports as JSON text.
// Layout version 2 added the atlas; version 1 files (tables) are read as before.
// Radiance is stored as float: half would halve the file at ~5e-4 relative error, below the
// noise floor, but DCP's change factors and bit-identical round trips are simpler in float.
#include <tilf/ilf/ilf.hpp>

#include <filesystem>

namespace tilf::ilf {

inline constexpr const char* kIlfFormat = "tilf-ilf";
inline constexpr int kIlfLayoutVersion = 2;

void save_ilf(const std::filesystem::path& path, const Ilf& ilf);
// Errors (missing, truncated, corrupted, wrong version, inconsistent sizes) throw
// std::runtime_error naming the file and what is wrong.
Ilf load_ilf(const std::filesystem::path& path);

nlohmann::json light_to_json(const Light& light);
Light light_from_json(const nlohmann::json& j);

}  // namespace tilf::ilf
