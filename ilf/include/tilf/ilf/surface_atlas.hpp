#pragma once
// The room's outgoing radiance stored on its surfaces (DESIGN.md §4, "radiance on the
// surfaces"): the room's triangles, split into charts no longer than a metre, each with a
// grid of texels over its barycentric coordinates. A texel holds the radiance its wall point
// sends towards the capture region, fused from every probe that sees the point (the nearest,
// sharpest views weigh most). A lookup casts the query ray to its wall point and reads the
// texels there, so it is as sharp from any point as the probes that saw that wall. On glossy
// surfaces a texel holds the base under the material's coat, and a lookup adds what the lobe
// reflects towards the query: the light models, scaled per texel by what the probes' views
// measured (`gloss`), and the room in the mirror direction (shade()).
#include <tilf/render/image.hpp>
#include <tilf/render/light.hpp>
#include <tilf/render/material.hpp>
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <vector>

namespace tilf::ilf {

// One chart: a triangle p(u, v) = p0 + u·e1 + v·e2 (u, v: Embree's barycentrics of the second
// and third vertex) with nu × nv texels, row-major from `first`: samples at the corners of a
// grid over the square [0, 1]² (texel (i, j) at u = i / (nu − 1), v = j / (nv − 1)), so that
// two charts sharing an edge both sample it and a lookup is continuous across it. Texels only
// beyond the triangle's diagonal are never read.
struct AtlasChart {
  Vec3 p0{0.0f}, e1{1, 0, 0}, e2{0, 0, 1};
  Vec3 normal{0, 1, 0};       // unit, the side the probes see (±normalize(e1 × e2), as modelled)
  std::int32_t surface = -1;  // Scene::surfaces index
  std::uint32_t nu = 2, nv = 2;  // ≥ 2
  std::uint32_t reserved = 0;    // zero: the chart is stored as is in .tilf files
  std::uint64_t first = 0;

  // The wall point texel (i, j) samples: its grid corner, moved a twentieth of a cell into
  // the triangle (a point on an edge may be seen past the corner it lies on, or lie outside
  // the room beyond the diagonal).
  Vec3 texel_point(std::uint32_t i, std::uint32_t j) const {
    const float du = 1.0f / static_cast<float>(nu - 1), dv = 1.0f / static_cast<float>(nv - 1);
    const float inset = 0.05f * std::min(du, dv);
    float s = std::max(static_cast<float>(i) * du, inset);
    float t = std::max(static_cast<float>(j) * dv, inset);
    const float limit = 1.0f - inset;
    if (const float over = s + t - limit; over > 0.0f) {
      s = std::clamp(s - 0.5f * over, inset, limit - inset);
      t = limit - s;
    }
    return p0 + s * e1 + t * e2;
  }
  // Whether a grid cell next to texel (i, j) overlaps the triangle.
  bool texel_read(std::uint32_t i, std::uint32_t j) const {
    const float a = static_cast<float>(i > 0 ? i - 1 : 0) / static_cast<float>(nu - 1);
    const float b = static_cast<float>(j > 0 ? j - 1 : 0) / static_cast<float>(nv - 1);
    return a + b < 1.0f;
  }
};
static_assert(sizeof(AtlasChart) == 72);

// Texel flags.
inline constexpr std::uint8_t kTexelRead = 1;      // a lookup can read it (AtlasChart::texel_read)
inline constexpr std::uint8_t kTexelMeasured = 2;  // fused from probe pixels no lamp covered
inline constexpr std::uint8_t kTexelFilled = 4;    // no probe saw it: filled from neighbours
inline constexpr std::uint8_t kTexelKnownFlags = 7;
// The largest gloss factor a texel may hold (the build clamps its fit to it).
inline constexpr float kMaxGloss = 4.0f;

// A surface whose material has a glossy lobe (stored as is in .tilf files).
struct AtlasGloss {
  std::int32_t surface = -1;  // Scene::surfaces index
  GlossyLobe::Kind kind = GlossyLobe::Kind::Dielectric;
  std::uint8_t reserved[3] = {0, 0, 0};  // zero
  float roughness = 0.1f, ior = 1.5f;
  Rgb f0{0.0f};

  GlossyLobe lobe() const { return {kind, roughness, ior, f0}; }
};
static_assert(sizeof(AtlasGloss) == 28);

// Where a ray meets the atlas, and the four texels a lookup blends there.
struct AtlasHit {
  float t = INFINITY;
  Vec3 point{0.0f};
  std::uint32_t chart = 0;
  std::array<std::uint64_t, 4> texel{};
  std::array<float, 4> weight{};
};

class SurfaceAtlas {
 public:
  std::vector<AtlasChart> charts;
  std::vector<Rgb> radiance;        // per texel, W sr^-1 m^-2
  std::vector<float> deviation;     // per texel: the spread of its views' luminance, relative
  std::vector<std::uint8_t> views;  // per texel: probe views fused (0: filled or unread)
  std::vector<std::uint8_t> flags;  // per texel: kTexel*
  std::vector<AtlasGloss> glossy;   // the glossy surfaces, by increasing surface index
  // Per texel, empty without glossy surfaces: the factor by which the probes' views saw the
  // lobe reflect the light models (1: as the material and the models predict; 0 elsewhere).
  std::vector<float> gloss;
  // Radiance of directions that leave the room (lat-long, scene frame), the mean of the
  // probes' views that meet nothing; black for a closed room.
  Image distant;

  SurfaceAtlas();
  SurfaceAtlas(const SurfaceAtlas&) = delete;
  SurfaceAtlas& operator=(const SurfaceAtlas&) = delete;
  SurfaceAtlas(SurfaceAtlas&&) noexcept;
  SurfaceAtlas& operator=(SurfaceAtlas&&) noexcept;
  ~SurfaceAtlas();

  std::size_t texel_count() const { return radiance.size(); }
  // The chart texel t belongs to, and the wall point it samples (AtlasChart::texel_point).
  std::size_t chart_of(std::uint64_t t) const;
  Vec3 texel_point(std::uint64_t t) const;
  std::size_t memory_bytes() const;

  // The same charts and texel flags with other radiance (one per texel), prepared.
  SurfaceAtlas with_radiance(std::vector<Rgb> radiance) const;

  // Checks the charts against the texel arrays and builds the ray-tracing structure; call once
  // after filling the arrays, before trace() or lookup(). Throws std::invalid_argument naming
  // what is inconsistent.
  void prepare();

  // The first wall the ray from origin along dir (unit) meets, or nothing.
  std::optional<AtlasHit> trace(const Vec3& origin, const Vec3& dir, float max_t = INFINITY) const;
  // What the hit's texels send out alike in every direction.
  Rgb read(const AtlasHit& hit) const {
    return blend(hit, [&](std::uint64_t t) { return radiance[t]; });
  }
  Rgb read_distant(const Vec3& dir) const;

  // What a glossy chart adds at wall point y seen along dir (the query's direction, towards
  // the wall): the share of the base that its coat lets out towards the viewer, the lobe
  // reflecting the light models (before a texel's gloss), and the lobe's albedo with what it
  // mirrors of the room (the wall the mirror direction meets, or the distant map there).
  struct GlossTerms {
    Rgb transmitted{1.0f};
    Rgb lights{0.0f};
    Rgb albedo{0.0f};
    Vec3 mirror{0.0f};
    std::optional<AtlasHit> mirror_hit;
  };
  std::optional<GlossTerms> gloss_terms(std::uint32_t chart, const Vec3& y, const Vec3& dir,
                                        std::span<const Light> lights) const;
  bool glossy_chart(std::uint32_t chart) const {
    return chart < chart_lobe_.size() && chart_lobe_[chart] != nullptr;
  }

  // Radiance the hit's wall point sends back along dir, texel(t) giving each texel's
  // view-independent radiance (the atlas's own, or a snapshot's): the blended texels; on a
  // glossy chart their transmitted share, plus gloss times the lobe's reflection of `lights`
  // (the light models of the state read), plus the lobe's albedo times the mirrored room.
  template <class Texel>
  Rgb shade(const AtlasHit& hit, const Vec3& dir, std::span<const Light> lights,
            const Texel& texel) const {
    const Rgb base = blend(hit, texel);
    if (!glossy_chart(hit.chart)) return base;
    const auto terms = gloss_terms(hit.chart, hit.point, dir, lights);
    if (!terms) return base;
    const float scale = blend_gloss(hit);
    const Rgb mirrored =
        terms->mirror_hit ? blend(*terms->mirror_hit, texel) : read_distant(terms->mirror);
    const Rgb out = terms->transmitted * base + scale * terms->lights + terms->albedo * mirrored;
    return is_finite(out) ? glm::max(out, Rgb(0.0f)) : Rgb(0.0f);
  }
  // Whether a segment between two points is blocked by the charts.
  bool blocked(const Vec3& from, const Vec3& to) const;
  // Radiance arriving at origin from dir under the light models `lights`: the wall it meets
  // (shade), or the distant map.
  Rgb lookup(const Vec3& origin, const Vec3& dir, std::span<const Light> lights) const;

 private:
  template <class Fail>
  void prepare_lobes(const Fail& fail);

  template <class Texel>
  Rgb blend(const AtlasHit& hit, const Texel& texel) const {
    Rgb out(0.0f);
    for (int k = 0; k < 4; ++k)
      if (hit.weight[k] > 0.0f) out += hit.weight[k] * texel(hit.texel[k]);
    return out;
  }
  float blend_gloss(const AtlasHit& hit) const;

  // A glossy surface's lobe, with its directional albedo tabulated over cos θo.
  struct Lobe {
    MaterialPtr material;
    std::array<Rgb, 32> albedo{};
  };
  static Lobe tabulate_lobe(MaterialPtr material);
  struct Tracer;
  std::unique_ptr<Tracer> tracer_;
  std::vector<Lobe> lobes_;              // one per `glossy` entry
  std::vector<const Lobe*> chart_lobe_;  // per chart: into lobes_, or null
};

}  // namespace tilf::ilf
