#pragma once
// The incident light field: the table of radiance on the capture region's boundary, its hit
// map (what each entry's line sees outside the region), and the direct lights extracted from
// the probes (SLF). It is render's IncidentLight for synthetic objects inside the region.
#include <tilf/ilf/layout.hpp>
#include <tilf/render/incident_light.hpp>
#include <tilf/render/light.hpp>

#include <cstdint>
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
  Layout layout;
  std::vector<Rgb> table;       // radiance per entry, layout.entry_count
  std::vector<HitRecord> hits;  // layout.entry_count
  std::vector<Light> lights;    // fitted light models, ids matched to the scene's
  std::string scene_hash;
  nlohmann::json provenance = nlohmann::json::object();  // build inputs and reports

  // Radiance arriving at origin from direction dir (unit), interpolated between the 16
  // nearest entries (cells × directions). With include_lights false, entries whose line sees
  // a light are left out (their weight goes to the others), so direct light can come from the
  // light models instead; all-light neighbourhoods give black.
  Rgb lookup(const Vec3& origin, const Vec3& dir, bool include_lights = true) const;

  // IncidentLight: the table without direct light (render adds that from `lights`).
  Rgb radiance(const Ray& ray) const override { return lookup(ray.origin, ray.dir, false); }
};

}  // namespace tilf::ilf
