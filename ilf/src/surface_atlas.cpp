#include "glossy_reflection.hpp"

#include <tilf/ilf/surface_atlas.hpp>
#include <tilf/render/embree.hpp>
#include <tilf/render/latlong.hpp>
#include <tilf/render/light_probe.hpp>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace tilf::ilf {

struct SurfaceAtlas::Tracer {
  EmbreeDevice device;
  RayScene scene{device};
};

SurfaceAtlas::SurfaceAtlas() = default;
SurfaceAtlas::~SurfaceAtlas() = default;
SurfaceAtlas::SurfaceAtlas(SurfaceAtlas&&) noexcept = default;
SurfaceAtlas& SurfaceAtlas::operator=(SurfaceAtlas&&) noexcept = default;

std::size_t SurfaceAtlas::memory_bytes() const {
  return charts.size() * sizeof(AtlasChart) + radiance.size() * sizeof(Rgb) +
         deviation.size() * sizeof(float) + views.size() + flags.size() +
         glossy.size() * sizeof(AtlasGloss) + gloss.size() * sizeof(float) +
         distant.pixels.size() * sizeof(Rgb);
}

std::size_t SurfaceAtlas::chart_of(std::uint64_t t) const {
  // Charts are in texel order: the last one starting at or before t.
  const auto after =
      std::upper_bound(charts.begin(), charts.end(), t,
                       [](std::uint64_t x, const AtlasChart& c) { return x < c.first; });
  return static_cast<std::size_t>(std::max<std::ptrdiff_t>(after - charts.begin() - 1, 0));
}

Vec3 SurfaceAtlas::texel_point(std::uint64_t t) const {
  const AtlasChart& c = charts[chart_of(t)];
  const std::uint64_t local = t - c.first;
  return c.texel_point(static_cast<std::uint32_t>(local % c.nu),
                       static_cast<std::uint32_t>(local / c.nu));
}

SurfaceAtlas SurfaceAtlas::with_radiance(std::vector<Rgb> values) const {
  SurfaceAtlas out;
  out.charts = charts;
  out.radiance = std::move(values);
  out.deviation = deviation;
  out.views = views;
  out.flags = flags;
  out.glossy = glossy;
  out.gloss = gloss;
  out.distant = distant;
  out.prepare();
  return out;
}

void SurfaceAtlas::prepare() {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("surface atlas: " + what);
  };
  std::uint64_t next = 0;
  std::vector<Vec3> vertices;
  std::vector<glm::uvec3> indices;
  vertices.reserve(3 * charts.size());
  for (std::size_t c = 0; c < charts.size(); ++c) {
    const AtlasChart& ch = charts[c];
    const std::string name = "chart " + std::to_string(c);
    if (!is_finite(ch.p0) || !is_finite(ch.e1) || !is_finite(ch.e2) || !is_finite(ch.normal))
      fail(name + " has a non-finite corner or normal");
    if (ch.nu < 2 || ch.nv < 2 || ch.nu > 65535 || ch.nv > 65535)
      fail(name + " must have 2..65535 texels per side");
    if (ch.first != next) fail(name + " does not start where the previous chart ends");
    next += static_cast<std::uint64_t>(ch.nu) * ch.nv;
    const auto base = static_cast<std::uint32_t>(vertices.size());
    vertices.insert(vertices.end(), {ch.p0, ch.p0 + ch.e1, ch.p0 + ch.e2});
    indices.emplace_back(base, base + 1, base + 2);
  }
  if (next != radiance.size() || deviation.size() != next || views.size() != next ||
      flags.size() != next)
    fail("the texel arrays must hold one element per chart texel (" + std::to_string(next) + ")");
  for (const std::uint8_t f : flags)
    if ((f & ~kTexelKnownFlags) != 0) fail("a texel has unknown flags");
  if (!distant.pixels.empty() && distant.width != 2 * distant.height)
    fail("the distant map must be lat-long (width = 2 x height)");
  prepare_lobes(fail);
  auto tracer = std::make_unique<Tracer>();
  if (!indices.empty()) tracer->scene.add_triangles(vertices, indices);
  tracer->scene.commit();
  tracer_ = std::move(tracer);
}

namespace {

constexpr std::size_t kAlbedoBins = 32;

// The bin of cos θo in a lobe's albedo table.
std::size_t albedo_bin(float cos_o) {
  const float x = std::clamp(cos_o, 0.0f, 1.0f) * static_cast<float>(kAlbedoBins);
  return std::min(static_cast<std::size_t>(x), kAlbedoBins - 1);
}

}  // namespace

SurfaceAtlas::Lobe SurfaceAtlas::tabulate_lobe(MaterialPtr material) {
  // The lobe's directional albedo ∫ f cos θi dωi per bin of cos θo, from its own importance
  // sampling on a 16 x 16 stratified grid: deterministic, so a loaded atlas equals the built one.
  Lobe lobe;
  constexpr int kGrid = 16;
  for (std::size_t b = 0; b < kAlbedoBins; ++b) {
    const float cos_o = (static_cast<float>(b) + 0.5f) / static_cast<float>(kAlbedoBins);
    const Vec3 wo(std::sqrt(std::max(1.0f - cos_o * cos_o, 0.0f)), 0.0f, cos_o);
    Rgb sum(0.0f);
    for (int i = 0; i < kGrid; ++i)
      for (int j = 0; j < kGrid; ++j) {
        const Vec2 u((static_cast<float>(i) + 0.5f) / kGrid,
                     (static_cast<float>(j) + 0.5f) / kGrid);
        if (const auto s = material->sample(wo, Vec2(0.0f), 0.5f, u);
            s.valid() && is_finite(s.weight))
          sum += s.weight;
      }
    lobe.albedo[b] = glm::clamp(sum / static_cast<float>(kGrid * kGrid), Rgb(0.0f), Rgb(1.0f));
  }
  lobe.material = std::move(material);
  return lobe;
}

template <class Fail>
void SurfaceAtlas::prepare_lobes(const Fail& fail) {
  if (!gloss.empty() && gloss.size() != radiance.size())
    fail("the gloss array must be empty or hold one factor per texel");
  if (!glossy.empty() && gloss.empty()) fail("glossy surfaces need a gloss array");
  for (const float g : gloss)
    if (!(g >= 0.0f && g <= kMaxGloss)) fail("a texel's gloss is outside [0, 4]");
  lobes_.clear();
  chart_lobe_.assign(charts.size(), nullptr);
  for (std::size_t k = 0; k < glossy.size(); ++k) {
    const AtlasGloss& g = glossy[k];
    const std::string name = "glossy surface " + std::to_string(k);
    if (g.surface < 0 || (k > 0 && g.surface <= glossy[k - 1].surface))
      fail(name + " must name surfaces in increasing order");
    if (g.kind != GlossyLobe::Kind::Dielectric && g.kind != GlossyLobe::Kind::Conductor)
      fail(name + " has an unknown kind");
    if (g.reserved[0] != 0 || g.reserved[1] != 0 || g.reserved[2] != 0)
      fail(name + " has non-zero reserved bytes");
    if (!(g.roughness > 0.0f && g.roughness <= 1.0f) || !(g.ior >= 1.0f && g.ior <= 100.0f) ||
        !is_finite(g.f0) || !(glm::all(glm::greaterThanEqual(g.f0, Rgb(0.0f)))) ||
        !(glm::all(glm::lessThanEqual(g.f0, Rgb(1.0f)))))
      fail(name + " has a roughness, ior or f0 out of range");
    lobes_.push_back(tabulate_lobe(make_glossy_lobe(g.lobe())));
  }
  for (std::size_t c = 0; c < charts.size(); ++c) {
    const auto it = std::lower_bound(
        glossy.begin(), glossy.end(), charts[c].surface,
        [](const AtlasGloss& g, std::int32_t surface) { return g.surface < surface; });
    if (it != glossy.end() && it->surface == charts[c].surface)
      chart_lobe_[c] = &lobes_[static_cast<std::size_t>(it - glossy.begin())];
  }
}

std::optional<AtlasHit> SurfaceAtlas::trace(const Vec3& origin, const Vec3& dir,
                                            float max_t) const {
  if (tracer_ == nullptr || !is_finite(origin) || !is_finite(dir)) return std::nullopt;
  const auto hit = tracer_->scene.intersect(Ray{origin, dir, 0.0f, max_t});
  if (!hit || hit->prim_id >= charts.size()) return std::nullopt;
  const AtlasChart& ch = charts[hit->prim_id];
  AtlasHit out;
  out.t = hit->t;
  out.point = origin + hit->t * dir;
  out.chart = hit->prim_id;
  // Bilinear between the grid's corners.
  const auto axis = [](float f, std::uint32_t n, std::uint32_t& i0, std::uint32_t& i1, float& w) {
    const float x = std::clamp(f, 0.0f, 1.0f) * static_cast<float>(n - 1);
    i0 = std::min(static_cast<std::uint32_t>(x), n - 2);
    i1 = i0 + 1;
    w = std::clamp(x - static_cast<float>(i0), 0.0f, 1.0f);
  };
  std::uint32_t i0, i1, j0, j1;
  float wu, wv;
  axis(hit->uv.x, ch.nu, i0, i1, wu);
  axis(hit->uv.y, ch.nv, j0, j1, wv);
  const auto index = [&](std::uint32_t i, std::uint32_t j) {
    return ch.first + static_cast<std::uint64_t>(j) * ch.nu + i;
  };
  out.texel = {index(i0, j0), index(i1, j0), index(i0, j1), index(i1, j1)};
  out.weight = {(1 - wu) * (1 - wv), wu * (1 - wv), (1 - wu) * wv, wu * wv};
  // A texel no lookup should read (beyond the diagonal) gives its weight to the others.
  float sum = 0.0f;
  for (int k = 0; k < 4; ++k) {
    if ((flags[out.texel[k]] & kTexelRead) == 0) out.weight[k] = 0.0f;
    sum += out.weight[k];
  }
  if (sum > 0.0f) {
    for (float& w : out.weight)
      w /= sum;
  } else {
    out.weight = {1.0f, 0.0f, 0.0f, 0.0f};
  }
  return out;
}

bool SurfaceAtlas::blocked(const Vec3& from, const Vec3& to) const {
  const Vec3 d = to - from;
  const float len = glm::length(d);
  constexpr float kEps = 1e-3f;  // m: off the wall the segment starts on, short of the lamp
  if (tracer_ == nullptr || !(len > 2.0f * kEps)) return false;
  return tracer_->scene.occluded(Ray{from, d / len, kEps, len - kEps});
}

float SurfaceAtlas::blend_gloss(const AtlasHit& hit) const {
  float out = 0.0f;
  for (int k = 0; k < 4; ++k)
    if (hit.weight[k] > 0.0f) out += hit.weight[k] * gloss[hit.texel[k]];
  return out;
}

std::optional<SurfaceAtlas::GlossTerms> SurfaceAtlas::gloss_terms(
    std::uint32_t chart, const Vec3& y, const Vec3& dir, std::span<const Light> lights) const {
  if (!glossy_chart(chart) || !is_finite(y) || !is_finite(dir)) return std::nullopt;
  const Lobe& lobe = *chart_lobe_[chart];
  const Vec3& n = charts[chart].normal;
  const Vec3 wo = -dir;
  const float cos_o = glm::dot(wo, n);
  if (!(cos_o > 0.0f)) return std::nullopt;  // seen from behind: the texels alone
  const Vec3 from = y + 1e-4f * n;
  GlossTerms out;
  out.albedo = lobe.albedo[albedo_bin(cos_o)];
  out.transmitted = Rgb(1.0f) - out.albedo;
  out.lights = detail::reflect_lights(*lobe.material, from, n, wo, lights,
                                      [&](const Vec3& a, const Vec3& b) { return blocked(a, b); });
  out.mirror = glm::normalize(2.0f * cos_o * n - wo);
  out.mirror_hit = trace(from, out.mirror);
  return out;
}

Rgb SurfaceAtlas::read_distant(const Vec3& dir) const {
  if (distant.pixels.empty() || !is_finite(dir)) return Rgb(0.0f);
  const LatLongTaps taps = latlong_taps(Mat3(1.0f), distant.width, distant.height, dir);
  Rgb out(0.0f);
  for (int k = 0; k < 4; ++k)
    out += taps.weight[k] * distant.pixels[taps.pixel[k]];
  return out;
}

Rgb SurfaceAtlas::lookup(const Vec3& origin, const Vec3& dir, std::span<const Light> lights) const {
  const auto hit = trace(origin, dir);
  if (!hit) return read_distant(dir);
  return shade(*hit, dir, lights, [&](std::uint64_t t) { return radiance[t]; });
}

}  // namespace tilf::ilf
