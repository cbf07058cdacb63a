#pragma once
// Building the static ILF from a probe set and the room geometry (DESIGN.md §4), as a surface
// atlas (atlas_build.hpp) or as the 4D table.
//
// The table: every entry's line is traced outward through the room (the hit map). Where it meets
// a surface at y, the probes that see y are re-projected onto it: probe k contributes the
// radiance it recorded in direction (y - x_k), weighted by how close that view is to the
// entry's own direction. This is exact for diffuse walls whatever the probe spacing, and
// keeps the captured texture. Lines that meet nothing fall back to the nearest parallel
// probe rays.
#include <tilf/ilf/atlas_build.hpp>
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/light_probe.hpp>
#include <tilf/render/scene.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace tilf::ilf {

enum class Representation { Atlas, Table };

struct BuildOptions {
  Representation representation = Representation::Atlas;
  AtlasOptions atlas;  // for Representation::Atlas
  // For Representation::Table (the atlas's face slices sample its faces at face_res too).
  int face_res = 32;         // cells along the capture region's longest edge
  int dir_res = 32;          // direction bins per side of each cell's hemisphere square
  int probes_per_entry = 4;  // nearest views blended per entry
  // Probe pixels whose footprint a light model covers are filled in from their neighbours;
  // the model's angular radius is widened by this many pixels, for its fitted position's error.
  float light_margin_pixels = 0.25f;
  // If set: the table's cells expected and counted, or the atlas's texels (atlas.progress
  // where that is not set).
  Progress* progress = nullptr;
};

struct BuildReport {
  double seconds = 0.0;
  std::size_t wall_entries = 0, light_entries = 0, empty_entries = 0;
  std::size_t unseen_entries = 0;  // wall entries no probe sees (read along their line)
  std::size_t filled_entries = 0;  // entries that blend filled-in pixels (kHitFilled)
  // Of those, the entries only masked probe pixels (LightProbe::valid) see: unmeasured, their
  // value a fill from measured neighbours, which DCP replaces by its model.
  std::size_t masked_entries = 0;
  std::uint64_t rays = 0;
  AtlasReport atlas;  // for Representation::Atlas (the entry counts stay 0)
};

// room: the scene's surfaces (its declared lights are ignored: the hit map uses the light
// models instead, as a real capture would). Probes must lie inside room.capture_region.
Ilf build_ilf(std::span<const LightProbe> probes, const Scene& room,
              std::vector<Light> light_models, const BuildOptions& options,
              BuildReport* report = nullptr);

}  // namespace tilf::ilf
