#pragma once
// The incident light field: the radiance the room sends into the capture region, in one of two
// representations: the surface atlas (radiance on the room's walls, surface_atlas.hpp), or
// the 4D table on the region's boundary with its hit map (what each entry's line sees outside
// the region); the direct lights extracted from the probes (SLF); and what the capture recorded
// for DCP to replay (capture_record.hpp). It is render's
// IncidentLight for synthetic objects inside the region.
#include <tilf/ilf/capture_record.hpp>
#include <tilf/ilf/layout.hpp>
#include <tilf/ilf/surface_atlas.hpp>
#include <tilf/render/incident_light.hpp>
#include <tilf/render/light.hpp>

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace tilf::ilf {

enum class HitKind : std::uint8_t { None = 0, Wall = 1, Light = 2 };

// HitRecord::flags. Filled: the entry blends probe pixels that a lamp covered, which ilf::build
// filled in from their neighbours, so its value is an estimate, not a measurement.
inline constexpr std::uint8_t kHitFilled = 1;
inline constexpr std::uint8_t kHitKnownFlags = kHitFilled;

// What an entry's line meets when traced outward from its cell centre (12 bytes, stored as is).
struct HitRecord {
  float distance = 0.0f;      // from the cell centre, m
  std::int32_t surface = -1;  // Scene::surfaces index for walls
  std::int16_t light = -1;    // Ilf::lights index for lights
  HitKind kind = HitKind::None;
  std::uint8_t flags = 0;  // kHit*

  // A wall whose value the probes measured.
  bool measured_wall() const { return kind == HitKind::Wall && (flags & kHitFilled) == 0; }
};
static_assert(sizeof(HitRecord) == 12);

struct Ilf final : public IncidentLight {
  Layout layout;           // the capture region; the table's cells and directions when it has one
  std::vector<Rgb> table;  // radiance per entry, layout.entry_count; empty with an atlas
  std::vector<HitRecord> hits;                // likewise
  std::shared_ptr<const SurfaceAtlas> atlas;  // prepared; null for a table
  std::vector<Light> lights;                  // fitted light models, ids matched to the scene's
  std::string scene_hash;
  std::string scene_path;  // the room's scene file the build traced, if known (for the CLI)
  CaptureRecord capture;   // the probes' poses and masks, the build's view options
  // Build inputs and reports for people (`tilf ilf info`): nothing reads it back.
  nlohmann::json provenance = nlohmann::json::object();

  // Radiance arriving at origin from direction dir (unit). From the atlas: the texels where
  // the ray meets a wall, or the light model it meets first when include_lights. From the
  // table: interpolated between the 16 nearest entries (cells × directions); with
  // include_lights false, entries whose line sees a light are left out (their weight goes to
  // the others), so direct light can come from the light models instead; all-light
  // neighbourhoods give black.
  Rgb lookup(const Vec3& origin, const Vec3& dir, bool include_lights = true) const;

  // The table and hit records, or the atlas, as held in memory.
  std::size_t memory_bytes() const {
    return atlas != nullptr ? atlas->memory_bytes()
                            : table.size() * sizeof(Rgb) + hits.size() * sizeof(HitRecord);
  }

  // The samples of wall radiance DCP propagates: the table's entries, or the atlas's texels.
  std::size_t sample_count() const { return atlas ? atlas->texel_count() : table.size(); }
  const Rgb& sample(std::size_t e) const { return atlas ? atlas->radiance[e] : table[e]; }
  // A sample the probes measured on a wall (not filled in over a lamp, nor a hole).
  bool measured_sample(std::size_t e) const {
    return atlas
               ? (atlas->flags[e] & (kTexelRead | kTexelMeasured)) == (kTexelRead | kTexelMeasured)
               : hits[e].measured_wall();
  }
  // A sample that holds an estimate instead (DCP replaces it by its model).
  bool estimated_sample(std::size_t e) const {
    return atlas ? (atlas->flags[e] & (kTexelRead | kTexelMeasured)) == kTexelRead
                 : (hits[e].flags & kHitFilled) != 0;
  }

  // IncidentLight: the ILF without direct light (render adds that from `lights`).
  Rgb radiance(const Ray& ray) const override { return lookup(ray.origin, ray.dir, false); }
  bool answers_anywhere() const override { return atlas != nullptr; }
};

}  // namespace tilf::ilf
