#include <tilf/ilf/surface_atlas.hpp>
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
         distant.pixels.size() * sizeof(Rgb);
}

SurfaceAtlas SurfaceAtlas::with_radiance(std::vector<Rgb> values) const {
  SurfaceAtlas out;
  out.charts = charts;
  out.radiance = std::move(values);
  out.deviation = deviation;
  out.views = views;
  out.flags = flags;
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
  auto tracer = std::make_unique<Tracer>();
  if (!indices.empty()) tracer->scene.add_triangles(vertices, indices);
  tracer->scene.commit();
  tracer_ = std::move(tracer);
}

std::optional<AtlasHit> SurfaceAtlas::trace(const Vec3& origin, const Vec3& dir,
                                            float max_t) const {
  if (tracer_ == nullptr || !is_finite(origin) || !is_finite(dir)) return std::nullopt;
  const auto hit = tracer_->scene.intersect(Ray{origin, dir, 0.0f, max_t});
  if (!hit || hit->prim_id >= charts.size()) return std::nullopt;
  const AtlasChart& ch = charts[hit->prim_id];
  AtlasHit out;
  out.t = hit->t;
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

Rgb SurfaceAtlas::read(const AtlasHit& hit) const {
  Rgb out(0.0f);
  for (int k = 0; k < 4; ++k)
    if (hit.weight[k] > 0.0f) out += hit.weight[k] * radiance[hit.texel[k]];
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

Rgb SurfaceAtlas::lookup(const Vec3& origin, const Vec3& dir) const {
  const auto hit = trace(origin, dir);
  return hit ? read(*hit) : read_distant(dir);
}

}  // namespace tilf::ilf
