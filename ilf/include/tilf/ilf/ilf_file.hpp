#pragma once
// The ILF database on disk: a .tilf container (tilf_file.hpp) whose JSON header describes the
// layout (region, resolutions, units, scene hash and path, "representation": "table" or
// "atlas") and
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
//   "provenance" build inputs and reports as JSON text, for people (nothing reads it back),
//   the capture record (capture_record.hpp):
//   "capture_options"      16 bytes: u32 views per entry, f32 footprint exponent, f32 light
//                          margin (pixels), u32 reserved (0),
//   "capture_probes"       64 bytes per probe: f32 position[3], f32 orientation[9] (column-major,
//                          probe → scene), u32 width, u32 height, u64 mask runs,
//   "capture_masks"        u32 (first pixel, count) per mask run, the probes' one after another,
//   "capture_light_state"  optional: the light state the probes were taken under, JSON text.
// Layout version 3 moved the capture record out of the provenance JSON into those sections;
// a reader refuses other versions (version 2 added the atlas).
// Radiance is stored as float: half would halve the file at ~5e-4 relative error, below the
// noise floor, but DCP's change factors and bit-identical round trips are simpler in float.
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/light_json.hpp>

#include <filesystem>
#include <string>

namespace tilf::ilf {

inline constexpr const char* kIlfFormat = "tilf-ilf";
inline constexpr int kIlfLayoutVersion = 3;

void save_ilf(const std::filesystem::path& path, const Ilf& ilf);
// Errors (missing, truncated, corrupted, wrong version, inconsistent sizes, a capture record
// that fails check_capture_record) throw std::runtime_error naming the file and what is wrong
// (the section, or the record's field).
Ilf load_ilf(const std::filesystem::path& path);

// The light models' JSON (render/light_json.hpp).
using tilf::light_from_json;
using tilf::light_to_json;

}  // namespace tilf::ilf
