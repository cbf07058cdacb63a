#include <tilf/ilf/upoints.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/sampling.hpp>

#include <tbb/parallel_for.h>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>
#include <vector>

namespace tilf::ilf {
namespace {

float radical_inverse2(std::uint32_t i) {
  i = (i << 16u) | (i >> 16u);
  i = ((i & 0x55555555u) << 1u) | ((i & 0xAAAAAAAAu) >> 1u);
  i = ((i & 0x33333333u) << 2u) | ((i & 0xCCCCCCCCu) >> 2u);
  i = ((i & 0x0F0F0F0Fu) << 4u) | ((i & 0xF0F0F0F0u) >> 4u);
  i = ((i & 0x00FF00FFu) << 8u) | ((i & 0xFF00FF00u) >> 8u);
  return static_cast<float>(i) * 0x1p-32f;
}

struct Piece {
  int surface;
  int triangle;  // -1: the surface's sphere
  double area;
};

// Uniform grid over the UPoints for neighbour queries: the occupied cells in an
// open-addressing table (a node-based map's lookups were most of a DCP precompute's linking),
// each cell's points in index order.
class UPointGrid {
 public:
  UPointGrid(std::span<const UPoint> points, float cell) : cell_(cell) {
    std::vector<std::pair<std::uint64_t, std::uint32_t>> keyed(points.size());
    for (std::uint32_t i = 0; i < points.size(); ++i)
      keyed[i] = {key(coord(points[i].position)), i};
    std::sort(keyed.begin(), keyed.end());
    std::size_t size = 16;
    while (size < 2 * keyed.size())
      size *= 2;
    mask_ = size - 1;
    slots_.assign(size, Slot{});
    order_.reserve(keyed.size());
    for (std::size_t i = 0; i < keyed.size();) {
      Slot& slot = slots_[free_slot(keyed[i].first)];
      slot.key = keyed[i].first;
      slot.begin = static_cast<std::uint32_t>(order_.size());
      for (; i < keyed.size() && keyed[i].first == slot.key; ++i)
        order_.push_back(keyed[i].second);
      slot.end = static_cast<std::uint32_t>(order_.size());
    }
  }

  // Calls f(index) for the points in the 3×3×3 cells around p.
  template <class F>
  void around(const Vec3& p, F&& f) const {
    const glm::ivec3 c = coord(p);
    for (int dz = -1; dz <= 1; ++dz)
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const Slot& slot = find(key(c + glm::ivec3(dx, dy, dz)));
          for (std::uint32_t i = slot.begin; i < slot.end; ++i)
            f(order_[i]);
        }
  }

 private:
  struct Slot {
    std::uint64_t key = kEmpty;
    std::uint32_t begin = 0, end = 0;
  };
  static constexpr std::uint64_t kEmpty = ~std::uint64_t{0};  // keys use 63 bits

  // Cells beyond ±2^20 alias in key() anyway; clamped there, a point kilometres outside any
  // room (a hostile .tilf's chart, found by tests/fuzz capture_views) converts without
  // undefined behaviour (NaN to the last cell).
  glm::ivec3 coord(const Vec3& p) const {
    constexpr float kLimit = 0x1p20f;
    glm::ivec3 c;
    for (int k = 0; k < 3; ++k) {
      const float v = std::floor(p[k] / cell_);
      c[k] = static_cast<int>(v < kLimit ? (v > -kLimit ? v : -kLimit) : kLimit);
    }
    return c;
  }
  static std::uint64_t key(const glm::ivec3& c) {
    const auto u = [](int v) { return static_cast<std::uint64_t>(v + (1 << 20)) & 0x1FFFFFu; };
    return (u(c.x) << 42u) | (u(c.y) << 21u) | u(c.z);
  }
  std::size_t home(std::uint64_t k) const {
    return static_cast<std::size_t>((k * 0x9E3779B97F4A7C15ull) >> 32u) & mask_;
  }
  std::size_t free_slot(std::uint64_t k) const {
    std::size_t i = home(k);
    while (slots_[i].key != kEmpty)
      i = (i + 1) & mask_;
    return i;
  }
  // The cell's slot, or an empty one (begin == end) when no point lies in it.
  const Slot& find(std::uint64_t k) const {
    std::size_t i = home(k);
    while (slots_[i].key != k && slots_[i].key != kEmpty)
      i = (i + 1) & mask_;
    return slots_[i];
  }

  float cell_;
  std::size_t mask_ = 0;
  std::vector<Slot> slots_;  // at most half full, so every probe ends
  std::vector<std::uint32_t> order_;
};

}  // namespace

std::vector<UPoint> sample_upoints(const Scene& room, int count, std::uint64_t seed) {
  if (count <= 0) throw std::invalid_argument("UPoints: count must be > 0");
  std::vector<Piece> pieces;
  double total = 0.0;
  for (int s = 0; s < static_cast<int>(room.surfaces.size()); ++s) {
    const Surface& surf = room.surfaces[s];
    if (surf.is_sphere) {
      const double a = 4.0 * std::numbers::pi * surf.sphere.radius * surf.sphere.radius;
      if (std::isfinite(a) && a > 0.0) pieces.push_back({s, -1, a}), total += a;
      continue;
    }
    const TriangleMesh& m = surf.mesh;
    for (int t = 0; t < static_cast<int>(m.indices.size()); ++t) {
      const glm::uvec3 idx = m.indices[t];
      const Vec3 e1 = m.positions[idx.y] - m.positions[idx.x];
      const Vec3 e2 = m.positions[idx.z] - m.positions[idx.x];
      const double a = 0.5 * glm::length(glm::cross(e1, e2));
      if (std::isfinite(a) && a > 1e-12) pieces.push_back({s, t, a}), total += a;
    }
  }
  if (pieces.empty()) throw std::invalid_argument("UPoints: the room has no surface area");

  Rng rng(seed, 0x75706f696e74ull);
  const float jitter = rng.uniform();
  const float rotate = rng.uniform();
  std::vector<UPoint> out;
  out.reserve(static_cast<std::size_t>(count));
  const float patch = static_cast<float>(total / count);
  std::size_t piece = 0;
  double below = 0.0;  // area of the pieces before `piece`
  for (int i = 0; i < count; ++i) {
    const double target = (i + jitter) / count * total;
    while (piece + 1 < pieces.size() && below + pieces[piece].area <= target)
      below += pieces[piece++].area;
    const Piece& p = pieces[piece];
    const float s = std::clamp(static_cast<float>((target - below) / p.area), 0.0f, 1.0f);
    const float v = std::fmod(radical_inverse2(static_cast<std::uint32_t>(i)) + rotate, 1.0f);
    const Surface& surf = room.surfaces[p.surface];
    UPoint u;
    u.surface = p.surface;
    u.area = patch;
    if (p.triangle < 0) {
      const Vec3 d = sample_uniform_sphere(Vec2(s, v));
      u.position = surf.sphere.center + surf.sphere.radius * d;
      u.normal = d;
    } else {
      const TriangleMesh& m = surf.mesh;
      const glm::uvec3 idx = m.indices[p.triangle];
      const Vec3 a = m.positions[idx.x], b = m.positions[idx.y], c = m.positions[idx.z];
      const float r = std::sqrt(s);
      u.position = (1.0f - r) * a + r * (1.0f - v) * b + r * v * c;
      u.normal = glm::normalize(glm::cross(b - a, c - a));
    }
    out.push_back(u);
  }
  return out;
}

namespace {

// The nearest kLinks UPoints of surface `surface` facing like ng around p, by a smooth kernel
// of radius h; the single nearest one if none is within h. False if the surface has none near.
bool link_point(const UPointGrid& grid, std::span<const UPoint> upoints, float h, const Vec3& p,
                const Vec3& ng, int surface, PointLink& out) {
  std::array<std::pair<float, std::uint32_t>, kLinks> best{};
  best.fill({-1.0f, 0u});
  float nearest_d2 = INFINITY;
  std::uint32_t nearest = 0;
  grid.around(p, [&](std::uint32_t k) {
    const UPoint& u = upoints[k];
    if (u.surface != surface || glm::dot(u.normal, ng) < 0.5f) return;
    const float d2 = glm::dot(u.position - p, u.position - p);
    if (d2 < nearest_d2) nearest_d2 = d2, nearest = k;
    const float q = 1.0f - d2 / (h * h);
    if (q <= 0.0f) return;
    const float w = q * q;
    if (w > best.back().first) {
      best.back() = {w, k};
      std::sort(best.begin(), best.end(), [](auto& l, auto& r) { return l.first > r.first; });
    }
  });
  float sum = 0.0f;
  for (const auto& [w, k] : best)
    sum += std::max(w, 0.0f);
  if (sum <= 0.0f) {
    if (!std::isfinite(nearest_d2)) return false;
    best[0] = {1.0f, nearest};
    sum = 1.0f;
  }
  for (int s = 0; s < kLinks; ++s) {
    out.upoint[s] = best[s].second;
    out.weight[s] = std::max(best[s].first, 0.0f) / sum;
  }
  return true;
}

// Kernel radius: reaches the next ring of patches.
float link_radius(std::span<const UPoint> upoints) {
  return 1.5f * std::sqrt(upoints.front().area);
}

// EntryLinks' 16-bit ids and surfaces.
void check_compact(std::span<const UPoint> upoints, std::size_t surfaces) {
  if (upoints.size() > 65536) throw std::invalid_argument("UPoint links: more than 65536 UPoints");
  if (surfaces > 32768) throw std::invalid_argument("UPoint links: more than 32768 surfaces");
}

}  // namespace

EntryLinks::EntryLinks(std::size_t n)
    : size_(n), slots_(n), distance_(n, INFINITY), surface_(n, -1) {}

std::size_t EntryLinks::index(std::size_t e) const {
  if (!compact_) return e;
  if (!bit(kept_bits_, e)) return kNone;
  const auto it = std::lower_bound(kept_.begin(), kept_.end(), e);
  return it != kept_.end() && *it == e ? static_cast<std::size_t>(it - kept_.begin()) : kNone;
}

void EntryLinks::set_wall(std::size_t e, float distance, int surface) {
  if (compact_) throw std::logic_error("EntryLinks::set_wall after keep_only");
  distance_[e] = distance;
  surface_[e] = static_cast<std::int16_t>(surface);
}

void EntryLinks::keep_only(const std::function<bool(std::size_t)>& keep) {
  if (compact_) throw std::logic_error("EntryLinks::keep_only twice");
  std::vector<std::uint64_t> bits((size_ + 63) / 64, 0), kept_bits(bits.size(), 0);
  std::vector<std::uint64_t> kept;
  std::vector<Slots> slots;
  std::vector<float> distance;
  std::vector<std::int16_t> surface;
  for (std::size_t e = 0; e < size_; ++e) {
    if (slots_[e].weight[0] > 0) bits[e >> 6] |= std::uint64_t{1} << (e & 63);
    if (!keep(e)) continue;
    kept_bits[e >> 6] |= std::uint64_t{1} << (e & 63);
    kept.push_back(e);
    slots.push_back(slots_[e]);
    distance.push_back(distance_[e]);
    surface.push_back(surface_[e]);
  }
  // Swapped in, so that the full arrays' memory is freed, not kept as capacity.
  slots_.swap(slots);
  distance_.swap(distance);
  surface_.swap(surface);
  kept_.swap(kept);
  linked_bits_.swap(bits);
  kept_bits_.swap(kept_bits);
  compact_ = true;
}

void EntryLinks::set(std::size_t e, const PointLink& link) {
  if (compact_) throw std::logic_error("EntryLinks::set after keep_only");
  Slots& out = slots_[e];
  out = {};
  std::uint32_t sum = 0;
  for (int s = 0; s < kLinks; ++s) {
    if (!(link.weight[s] > 0.0f)) continue;
    out.upoint[s] = static_cast<std::uint16_t>(link.upoint[s]);
    // A used slot stays used however small its weight.
    out.weight[s] =
        static_cast<std::uint16_t>(std::clamp(std::lround(65535.0f * link.weight[s]), 1L, 65535L));
    sum += out.weight[s];
  }
  if (sum == 0) return;
  // The largest weight takes the rounding, so that the weights sum to exactly 65535.
  const auto largest = std::max_element(out.weight.begin(), out.weight.end());
  *largest = static_cast<std::uint16_t>(static_cast<std::int64_t>(*largest) + 65535 - sum);
}

EntryLinks link_entries(const Layout& layout, const RenderScene& room,
                        std::span<const UPoint> upoints) {
  check_compact(upoints, room.scene().surfaces.size());
  EntryLinks links(layout.entry_count);
  if (upoints.empty()) return links;
  const float h = link_radius(upoints);
  const UPointGrid grid(upoints, h);
  std::vector<std::size_t> linked(layout.cell_count(), 0);

  tbb::parallel_for(std::size_t{0}, layout.cell_count(), [&](std::size_t cell) {
    const auto [face, i, j] = layout.cell(cell);
    const Vec3 x = layout.cell_center(face, i, j);
    for (int b = 0; b < layout.dir_res; ++b) {
      for (int a = 0; a < layout.dir_res; ++a) {
        const std::size_t e = layout.index(face, i, j, a, b);
        const auto hit = room.intersect(Ray{x, layout.bin_direction(face, a, b), 0.0f, INFINITY});
        if (!hit || hit->surface < 0) continue;
        links.set_wall(e, hit->t, hit->surface);
        PointLink pl;
        if (!link_point(grid, upoints, h, hit->p, hit->ng, hit->surface, pl)) continue;
        links.set(e, pl);
        ++linked[cell];
      }
    }
  });
  for (const std::size_t n : linked)
    links.linked += n;
  return links;
}

EntryLinks link_texels(const SurfaceAtlas& atlas, std::span<const UPoint> upoints) {
  std::size_t surfaces = 0;
  for (const AtlasChart& c : atlas.charts)
    surfaces = std::max(surfaces, static_cast<std::size_t>(c.surface) + 1);
  check_compact(upoints, surfaces);
  EntryLinks links(atlas.texel_count());
  if (upoints.empty()) return links;
  const float h = link_radius(upoints);
  const UPointGrid grid(upoints, h);
  std::vector<std::size_t> linked(atlas.charts.size(), 0);
  tbb::parallel_for(std::size_t{0}, atlas.charts.size(), [&](std::size_t ci) {
    const AtlasChart& c = atlas.charts[ci];
    const Vec3 modelled = glm::normalize(glm::cross(c.e1, c.e2));  // as the UPoints face
    for (std::uint32_t j = 0; j < c.nv; ++j) {
      for (std::uint32_t i = 0; i < c.nu; ++i) {
        const std::uint64_t t = c.first + static_cast<std::uint64_t>(j) * c.nu + i;
        if ((atlas.flags[t] & kTexelRead) == 0) continue;
        links.set_wall(t, INFINITY, c.surface);
        PointLink pl;
        if (!link_point(grid, upoints, h, c.texel_point(i, j), modelled, c.surface, pl)) continue;
        links.set(t, pl);
        ++linked[ci];
      }
    }
  });
  for (const std::size_t k : linked)
    links.linked += k;
  return links;
}

std::vector<PointLink> link_points(std::span<const UPoint> points,
                                   std::span<const UPoint> upoints) {
  std::vector<PointLink> out(points.size());
  if (upoints.empty()) return out;
  const float h = link_radius(upoints);
  const UPointGrid grid(upoints, h);
  tbb::parallel_for(std::size_t{0}, points.size(), [&](std::size_t i) {
    const UPoint& p = points[i];
    if (p.surface >= 0) link_point(grid, upoints, h, p.position, p.normal, p.surface, out[i]);
  });
  return out;
}

std::vector<std::vector<std::uint32_t>> upoint_neighbours(std::span<const UPoint> upoints,
                                                          float radius) {
  std::vector<std::vector<std::uint32_t>> out(upoints.size());
  if (upoints.empty() || !(radius > 0.0f)) return out;
  const UPointGrid grid(upoints, radius);
  tbb::parallel_for(std::size_t{0}, upoints.size(), [&](std::size_t j) {
    const UPoint& a = upoints[j];
    grid.around(a.position, [&](std::uint32_t k) {
      const UPoint& b = upoints[k];
      if (b.surface == a.surface && glm::dot(a.normal, b.normal) >= 0.5f &&
          glm::dot(b.position - a.position, b.position - a.position) <= radius * radius)
        out[j].push_back(k);
    });
  });
  return out;
}

UPointObservation observe_upoints(const Ilf& ilf, const EntryLinks& links, std::size_t count,
                                  const std::function<bool(std::size_t)>& unseen) {
  UPointObservation obs;
  obs.radiance.assign(count, Rgb(0.0f));
  obs.weight.assign(count, 0.0f);
  for (std::size_t e = 0; e < links.size(); ++e) {
    if (!ilf.measured_sample(e)) continue;  // filled in over a lamp: not observed
    if (unseen && unseen(e)) continue;
    const Rgb v = ilf.sample(e);
    if (!is_finite(v)) continue;
    for (int s = 0; s < kLinks; ++s) {
      const float w = links.weight(e, s);
      if (w <= 0.0f) continue;
      obs.radiance[links.upoint(e, s)] += w * v;
      obs.weight[links.upoint(e, s)] += w;
    }
  }
  for (std::size_t k = 0; k < count; ++k) {
    if (obs.weight[k] > 0.0f) obs.radiance[k] /= obs.weight[k];
  }
  return obs;
}

}  // namespace tilf::ilf
