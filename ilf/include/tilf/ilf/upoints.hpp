#pragma once
// UPoints (DESIGN.md §5.1): points spread over the room's surfaces by area, the patches on
// which DCP solves the light transport, and the links from ILF entries to the UPoints around
// the wall point each entry sees.
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/render_scene.hpp>

#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace tilf::ilf {

struct UPoint {
  Vec3 position{0.0f};
  Vec3 normal{0.0f, 1.0f, 0.0f};  // unit, the side the surface faces
  float area = 0.0f;              // m² of the patch it stands for
  int surface = -1;               // Scene::surfaces index
};

// count points over all surfaces (meshes and spheres), equal patch areas: a stratified sweep
// along the surfaces' area distribution with a radical-inverse second coordinate, so that
// each triangle gets a Hammersley set, even where triangles are smaller than a patch.
// Degenerate (zero-area or non-finite) triangles get no points. seed rotates the pattern.
std::vector<UPoint> sample_upoints(const Scene& room, int count, std::uint64_t seed);

inline constexpr int kLinks = 4;

// Up to kLinks UPoints around a wall point, with weights that sum to 1 (weight 0: unused slot).
struct PointLink {
  std::array<std::uint32_t, kLinks> upoint{};
  std::array<float, kLinks> weight{};
};

// Per ILF entry, its PointLink to the UPoints around the wall point its line meets, and that
// wall (traced through the room's surfaces alone). An entry with no links (its line leaves the
// room) keeps its captured radiance under every light state. 22 bytes an entry, where 32-bit
// ids and float weights took 40: UPoint ids in 16 bits (link_entries refuses more than 65536
// UPoints; DCP allows 16384), weights in 16 bits summing to exactly 65535 (each within 2^-17
// of the float it stands for, the largest, which takes the rounding, within 2^-14), the wall's
// surface in 16 bits. keep_only() then drops what other data answers: DCP keeps them for 1.5 %
// of the studio's 2.8 M-entry table (issue 22: 60 MB less).
class EntryLinks {
 public:
  struct Slots {
    std::array<std::uint16_t, kLinks> upoint{};
    std::array<std::uint16_t, kLinks> weight{};  // / 65535; 0: unused
  };

  // n entries without links, at infinite distance on no surface.
  explicit EntryLinks(std::size_t n = 0);
  std::size_t size() const { return size_; }
  std::size_t linked = 0;  // entries with at least one link

  bool has_links(std::size_t e) const {
    return compact_ ? bit(linked_bits_, e) : slots_[e].weight[0] > 0;
  }
  // Whether entry e's slots and wall are held (every entry's until keep_only()).
  bool kept(std::size_t e) const { return !compact_ || bit(kept_bits_, e); }
  // Link s of entry e (weight 0 where e has none, or it was not kept).
  float weight(std::size_t e, int s) const {
    const std::size_t i = index(e);
    return i == kNone ? 0.0f : static_cast<float>(slots_[i].weight[s]) * (1.0f / 65535.0f);
  }
  std::uint32_t upoint(std::size_t e, int s) const {
    const std::size_t i = index(e);
    return i == kNone ? 0u : slots_[i].upoint[s];
  }
  // The wall entry e's line meets: infinitely far on surface -1 where none (or not kept).
  float distance(std::size_t e) const {
    const std::size_t i = index(e);
    return i == kNone ? INFINITY : distance_[i];
  }
  int surface(std::size_t e) const {
    const std::size_t i = index(e);
    return i == kNone ? -1 : surface_[i];
  }

  // Entry e links as `link` does (quantised); its line meets the wall at distance on surface.
  // Only before keep_only().
  void set(std::size_t e, const PointLink& link);
  void set_wall(std::size_t e, float distance, int surface);
  // Keeps the slots and wall of the entries keep(e) names; the others answer has_links() only.
  void keep_only(const std::function<bool(std::size_t)>& keep);

 private:
  static constexpr std::size_t kNone = SIZE_MAX;
  std::size_t index(std::size_t e) const;  // of e's slots and wall, kNone if not held

  std::size_t size_ = 0;
  std::vector<Slots> slots_;  // per entry, or per kept entry
  std::vector<float> distance_;
  std::vector<std::int16_t> surface_;
  bool compact_ = false;                                // after keep_only():
  std::vector<std::uint64_t> kept_;                     // the entries held, sorted
  std::vector<std::uint64_t> linked_bits_, kept_bits_;  // has_links(), kept() of every entry
  static bool bit(const std::vector<std::uint64_t>& bits, std::size_t e) {
    return (bits[e >> 6] >> (e & 63)) & 1u;
  }
};

// Traces every entry's line against the room's surfaces only (lights ignored, so that the
// entries that saw a lamp link to the wall behind it) and links it to the nearest UPoints on
// the same surface facing the same way, weighted by a smooth kernel of the patch spacing.
EntryLinks link_entries(const Layout& layout, const RenderScene& room,
                        std::span<const UPoint> upoints);

// The same links for the texels of an atlas (entries are texels; distance stays infinite):
// from each read texel's centre on its chart's side.
EntryLinks link_texels(const SurfaceAtlas& atlas, std::span<const UPoint> upoints);

// The same links for arbitrary wall points (position, the normal facing the viewer, surface);
// points with surface -1 or no UPoint of their surface nearby get weight 0 everywhere.
std::vector<PointLink> link_points(std::span<const UPoint> points, std::span<const UPoint> upoints);

// For each UPoint, the UPoints within radius on the same surface facing the same way (itself
// included).
std::vector<std::vector<std::uint32_t>> upoint_neighbours(std::span<const UPoint> upoints,
                                                          float radius);

// Hit points of the entries' lines, or the atlas's texels (for the captured radiance of each
// UPoint).
struct UPointObservation {
  std::vector<Rgb> radiance;  // weighted mean of the linked entries' table values
  std::vector<float> weight;  // sum of link weights: how well the capture saw the patch
};
// Entries unseen(e) names (if given) recorded other walls than their own (CaptureViews::unseen)
// and are left out.
UPointObservation observe_upoints(const Ilf& ilf, const EntryLinks& links, std::size_t count,
                                  const std::function<bool(std::size_t)>& unseen = {});

}  // namespace tilf::ilf
