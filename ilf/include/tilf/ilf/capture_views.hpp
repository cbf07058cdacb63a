#pragma once
// The capture's own views of the room, replayed for DCP's light models (DESIGN.md §5.4).
//
// A capture blurs what it sees: each probe pixel averages the wall over its footprint
// (decimetres a few metres away, more at grazing angles), and ilf::build blends several probes
// per entry by bilinear lookups, so a spot's pool has a soft edge in the table and a new
// capture softens the moved pool the same way. DCP therefore reads its model through the same
// views: the first bounce of each light is "captured" at every probe pixel from wall points
// spread over the pixel, and each entry blends those pixels exactly as ilf::build blended the
// probes. Later bounces are smooth: each pixel gathers them from the UPoints around its wall
// points, which still mixes surfaces where a pixel straddles an edge, as the capture did.
// An atlas texel no probe view reaches (a hole the build filled) is replayed at its own wall
// point, as if a probe sat on it: DCP then lights it as sharply as the light's closed form and
// one shadow test allow, where the UPoints' interpolation would blur a shadow over decimetres.
// A texel the probes do see gets its own wall point too, beside its views (own_point()): the
// snapshot compares the model there with the model through the views to sharpen the capture.
// Pixels a probe's mask marks unmeasured (CapturedProbe::masked) are never replayed:
// views avoid them as ilf::build's did, and an entry (texel) only they see is replayed at its
// own wall point too.
#include <tilf/ilf/ilf.hpp>
#include <tilf/ilf/transport.hpp>
#include <tilf/ilf/upoints.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <functional>
#include <span>
#include <vector>

namespace tilf::ilf {

// Where an entry's line meets its wall and the line's direction (a texel: its own point, the
// direction unused): what an entry's views look at.
struct EntryLine {
  Vec3 wall{0.0f};
  Vec3 dir{0.0f, 0.0f, 1.0f};
};

// Entry e's line in ilf: a table entry's from its cell centre along its direction, the wall at
// distance (its links' wall); an atlas texel's own point.
EntryLine entry_line(const Ilf& ilf, std::size_t e, float distance);

class CaptureViews {
 public:
  CaptureViews() = default;  // no views: empty(), every entry reads the UPoints

  // The probes of the capture record (Ilf::capture, filled by build_ilf), traced through room (its
  // surfaces; lights ignored) at subsamples × subsamples wall points per pixel (fewer if that
  // would make more than max_points in all, but at least one), and the views of every wall
  // entry whose line meets the room at links.distance; for an atlas, of every texel the build
  // fused from probe views, chosen as it chose them ("entries" are then texels), and of every
  // other read texel, and every entry only masked probe pixels see, its own wall point
  // (own_view()), with the record's view options. Throws std::invalid_argument naming the
  // field when the record fails check_capture_record (an Ilf made in code; load_ilf checks
  // files), and builds nothing; a record without probes gives no views.
  CaptureViews(const Ilf& ilf, const RenderScene& room, const EntryLinks& links, int subsamples,
               std::size_t max_points = SIZE_MAX);
  int subsamples() const { return n_; }  // wall points per pixel side

  bool empty() const { return pixel_count_ == 0; }
  std::size_t pixel_count() const { return pixel_count_; }    // over all probes, own views too
  std::size_t wall_points() const { return points_.size(); }  // incl. samples meeting nothing
  std::size_t viewed_entries() const { return viewed_; }      // through probes' views
  std::size_t own_view_entries() const { return own_.size(); }
  std::size_t own_point_entries() const { return own_points_; }  // with views and own_point()
  // Entries (texels) whose wall point only pixels a probe's mask marks unmeasured see: they
  // get no probe views, never those pixels, and are replayed at their own wall point.
  std::size_t masked_entries() const { return masked_; }
  bool own_view(std::size_t e) const { return std::binary_search(own_.begin(), own_.end(), e); }

  // Links every wall point to the UPoints around it (at most 65536 of them), and so each pixel,
  // for gather(). The wall points' links are kept for set_albedo until drop_point_links: an
  // albedo fit sets the albedo a few times over the same links, which cost a third of the
  // precompute to find.
  void link_upoints(std::span<const UPoint> upoints);
  // The wall points' albedo, from the UPoints' (1 until this is called) through the links;
  // std::logic_error before link_upoints or after drop_point_links.
  void set_albedo(std::span<const Rgb> albedo);
  void drop_point_links();

  // A smooth field over the UPoints (e.g. the radiance of the later bounces) as each probe
  // pixel records it: averaged over the pixel's wall points, probe-major. Zero before
  // link_upoints.
  std::vector<Rgb> gather(std::span<const Rgb> field) const;

  // The first bounce of light (at its base emission) per probe pixel: the radiance ρ/π·E the
  // probe would record from the light's direct irradiance alone. The closed form is averaged
  // over the pixel's wall points; visibility is one shadow test per pixel (light_samples rays),
  // and tiles of pixels the light cannot reach cost nothing. stats count pixels: lit (shadow
  // rays cast) and skipped.
  std::vector<Rgb> first_bounce(const Light& light, const RenderScene& room, int light_samples,
                                std::uint64_t seed, DirectStats* stats = nullptr) const;

  // Entry e has views to blend(): probes' or its own wall point's.
  bool viewed(std::size_t e) const { return !views_.empty() && used(view_bits(e * stride_)); }
  // Entry e is unseen: no probe saw its wall point, so the capture recorded there (and e's
  // views replay) the nearest probes' view along the entry's line. That shows other walls, so
  // it is no measurement of the UPoints e links to.
  bool unseen(std::size_t e) const {
    return !unseen_.empty() && ((unseen_[e >> 6] >> (e & 63)) & 1u) != 0;
  }
  std::size_t unseen_entries() const { return unseen_count_; }
  // Entry e's blend of per-pixel values (probe-major), as ilf::build blended the probes, e's
  // line as SnapshotBase::line gives it: each view's bilinear taps are found again from it.
  Rgb blend(std::span<const Rgb> pixels, std::size_t e, const EntryLine& line) const;
  // Two fields' blends at once, the taps found once (a snapshot's model then and now).
  std::array<Rgb, 2> blend(std::span<const Rgb> a, std::span<const Rgb> b, std::size_t e,
                           const EntryLine& line) const;
  // An atlas texel fused from probe views also has its own wall point, replayed as one more
  // "pixel": the model there as sharp as the closed form allows, beside the model as the
  // capture's views blurred it. The pixel's value, or nullptr for other entries.
  const Rgb* own_point(std::span<const Rgb> pixels, std::size_t e) const {
    if (e >= own_pixel_.size() || own_pixel_[e] == kNoPixel) return nullptr;
    return pixels.data() + own_pixel_[e];
  }

 private:
  // A probe of the capture, or a row of texels' own wall points (one point per "pixel").
  struct Probe {
    Vec3 position{0.0f};
    Mat3 orientation{1.0f};
    int width = 0, height = 0;
    int subsamples = 1;           // wall points per pixel side
    std::size_t offset = 0;       // of its first pixel in the probe-major pixel arrays
    std::size_t first_point = 0;  // of its first pixel's wall points in points_
  };
  // One probe's bilinear lookup in direction (y − probe), as LightProbe::radiance, y the
  // entry's wall point: the probe and the view's weight in the entry (/4095; 0: unused) in
  // 12 bits each, 3 bytes, the taps found again from the entry's line when read (issue 22:
  // storing them took 8 bytes a view, 89 MB on the studio's 2.8 M-entry table; now 33).
  struct View {
    std::uint32_t probe = 0, weight = 0;
  };
  static constexpr std::uint32_t kWeightOne = 4095;
  static std::uint32_t pack(const View& v) { return v.weight | (v.probe << 12); }
  static View unpack(std::uint32_t bits) { return {bits >> 12, bits & 0xFFFu}; }
  static bool used(std::uint32_t bits) { return (bits & 0xFFFu) != 0; }
  std::uint32_t view_bits(std::size_t slot) const {
    const std::uint8_t* b = views_.data() + 3 * slot;
    return b[0] | (std::uint32_t{b[1]} << 8) | (std::uint32_t{b[2]} << 16);
  }
  void set_view_bits(std::size_t slot, std::uint32_t bits) {
    std::uint8_t* b = views_.data() + 3 * slot;
    b[0] = bits & 0xFFu, b[1] = (bits >> 8) & 0xFFu, b[2] = (bits >> 16) & 0xFFu;
  }
  // The probe of an own view (own_view()): the pixel is found from the entry's rank in own_.
  static constexpr std::uint32_t kOwnProbe = 0xFFF;
  template <std::size_t N>
  std::array<Rgb, N> blend_fields(const std::array<std::span<const Rgb>, N>& fields, std::size_t e,
                                  const EntryLine& line) const;
  // Checks that every probe and the rows of own points an atlas may add have 12-bit indices.
  void size_views(const Ilf& ilf);
  // A row of own views holds at most this many texels (its tiles' x then fits 16 bits).
  static constexpr std::size_t kOwnRow = 65534;

  // A block of pixels of one probe, bounded by a ball around their wall points.
  struct Tile {
    std::uint32_t probe = 0;
    std::uint16_t x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    Vec3 center{0.0f};
    float radius = -1.0f;  // < 0: no wall points
  };
  static constexpr int kTile = 8;

  // The constructor's stages. The record's probes (probes_, pixel_count_), and per probe its
  // masked pixels (1: masked; empty: none).
  std::vector<std::vector<std::uint8_t>> read_probes(const CaptureRecord& record);
  // Per probe the pixels views avoid where they can: filled in over a lamp, or masked.
  std::vector<std::vector<std::uint8_t>> avoided_pixels(
      const Ilf& ilf, const std::vector<std::vector<std::uint8_t>>& masked) const;
  // Each probe pixel's subsamples² wall points (fewer if more than max_points in all).
  void trace_wall_points(const RenderScene& room, int subsamples, std::size_t max_points);
  // A table's wall entries' views, as ilf::build chose them; an entry only masked pixels see
  // at its own wall point.
  void table_views(const Ilf& ilf, const RenderScene& room, const EntryLinks& links,
                   std::span<const Vec3> positions,
                   std::span<const std::vector<std::uint8_t>> filled,
                   const std::function<bool(int, const Vec3&)>& reads_masked);
  // reads_masked(probe, d): the probe's lookup in direction d reads a masked pixel.
  void atlas_views(const SurfaceAtlas& atlas, const CaptureRecord& record, const RenderScene& room,
                   std::span<const Vec3> positions,
                   std::span<const std::vector<std::uint8_t>> filled,
                   const std::function<bool(int, const Vec3&)>& reads_masked);
  // An entry (texel) replayed at its own wall point, as if a probe sat on it.
  struct OwnPoint {
    std::uint64_t entry = 0;
    Vec3 position{0.0f}, normal{0.0f};
    int surface = -1;
  };
  // Entries (sorted) replayed at their own wall points: as their only view (entries without
  // views), or as own_point() beside their views.
  void own_views(std::span<const OwnPoint> points, bool as_view);
  // Tiles of tile_w × tile_h pixels over probe pi, bounded by its wall points.
  void add_tiles(std::uint32_t pi, int tile_w, int tile_h);
  // views_[slot]: probe's lookup, with its weight.
  void set_view(std::size_t slot, int probe, float weight);

  // Wall point positions in 16 bits an axis over the room's bounds: steps of 0.15 mm in a
  // 10 m room, 0.8 mm in a 50 m hall.
  struct PointFrame {
    Vec3 origin{0.0f}, step{1.0f};
    explicit PointFrame(const Bounds3& room = {});
    std::array<std::uint16_t, 3> encode(const Vec3& p) const;
    Vec3 decode(const std::array<std::uint16_t, 3>& q) const;
  };
  // A wall point of a pixel, 14 bytes (issue 22: a UPoint and an Rgb albedo took 44, 108 MB
  // at the studio's 2.5 M; floats, halves and a surface 24): the position in the room's
  // PointFrame, the normal octahedral in 2 × 16 bits (within 1e-4 rad), the albedo in RGB9E5
  // (half.hpp; within 2^-9 of its largest channel). The wall points' surfaces are kept for
  // linking only (point_surface_).
  struct WallPoint {
    std::array<std::uint16_t, 3> at{};
    std::array<std::uint16_t, 2> normal{kMiss, kMiss};  // kMiss: the sample met nothing
    std::array<std::uint16_t, 2> albedo{};
    static constexpr std::uint16_t kMiss = 0xFFFF;  // never an octahedral coordinate

    WallPoint() = default;
    WallPoint(const PointFrame& frame, const Vec3& p, const Vec3& n);
    bool hit() const { return normal[0] != kMiss; }
    Vec3 position(const PointFrame& frame) const { return frame.decode(at); }
    Vec3 unit_normal() const;
    Rgb rho() const;
    void set_rho(const Rgb& albedo);
  };
  static_assert(sizeof(WallPoint) == 14);
  UPoint upoint(std::size_t point) const;  // for linking: point_surface_ must be kept

  std::vector<Probe> probes_;
  std::vector<Tile> tiles_;
  std::size_t pixel_count_ = 0;
  PointFrame frame_;
  float shadow_offset_ = 0.0f;     // from a wall point along its normal: epsilon and a step
  std::vector<WallPoint> points_;  // a probe's subsamples² wall points per pixel, pixel by pixel
  std::vector<std::int16_t> point_surface_;  // per wall point, until drop_point_links
  // Per pixel, the UPoints its wall points link to and their summed weights (CSR).
  std::vector<std::uint32_t> pixel_begin_, pixel_upoint_;
  std::vector<float> pixel_weight_;
  // Per wall point, link_upoints's links, 16-bit ids (24 bytes a point, until dropped).
  struct PointLinks {
    std::array<std::uint16_t, kLinks> upoint{};
    std::array<float, kLinks> weight{};
  };
  std::vector<PointLinks> point_links_;
  int n_ = 1;  // wall points per pixel side of the capture's probes
  // Corner samples within this fraction of each other: the pixel is smooth, four suffice.
  static constexpr float kSmooth = 0.1f;
  std::vector<std::uint8_t> views_;    // stride_ per entry, 3 bytes each (view_bits)
  std::vector<std::uint64_t> unseen_;  // unseen() of every entry, a bit each
  std::size_t unseen_count_ = 0;
  std::vector<std::uint64_t> own_;   // the entries replayed at their own wall point, sorted
  std::size_t own_first_pixel_ = 0;  // own_[k]'s pixel is own_first_pixel_ + k
  static constexpr std::uint32_t kNoPixel = UINT32_MAX;
  std::vector<std::uint32_t> own_pixel_;  // per texel with views: its own point's pixel
  std::size_t own_points_ = 0;
  int stride_ = 0;
  std::size_t viewed_ = 0, masked_ = 0;
};

}  // namespace tilf::ilf
