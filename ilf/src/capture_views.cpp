#include <tilf/ilf/capture_views.hpp>
#include <tilf/ilf/half.hpp>
#include <tilf/render/light_probe.hpp>

#include <tbb/combinable.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <array>
#include <cstdio>
#include <functional>
#include <stdexcept>

#include "probe_views.hpp"

namespace tilf::ilf {
namespace {

// Drops the views that read a pixel the probe's mask marks unmeasured (masked(probe) true) and
// renormalises the others: the capture measured nothing there, so DCP must not replay it.
// Returns how many remain.
template <class Masked>
int without_masked(std::array<detail::ProbeView, detail::kMaxViews>& views, int m,
                   const Masked& masked) {
  int kept = 0;
  float wsum = 0.0f;
  for (int t = 0; t < m; ++t) {
    if (masked(views[t].probe)) continue;
    wsum += views[t].weight;
    views[kept++] = views[t];
  }
  for (int t = 0; t < kept; ++t)
    views[t].weight /= wsum;
  return kept;
}

// Octahedral: the unit sphere folded onto [-1, 1]², each coordinate in 16 bits (65535 steps,
// so that the axes, the walls' usual normals, are exact).
std::array<std::uint16_t, 2> encode_normal(const Vec3& n) {
  Vec3 v = n / (std::abs(n.x) + std::abs(n.y) + std::abs(n.z));
  Vec2 p(v.x, v.y);
  if (v.z < 0.0f) {
    p = (Vec2(1.0f) - glm::abs(Vec2(v.y, v.x))) *
        Vec2(v.x >= 0.0f ? 1.0f : -1.0f, v.y >= 0.0f ? 1.0f : -1.0f);
  }
  const auto q = [](float c) {
    return static_cast<std::uint16_t>(std::lround((std::clamp(c, -1.0f, 1.0f) + 1.0f) * 32767.0f));
  };
  return {q(p.x), q(p.y)};
}

Vec3 decode_normal(const std::array<std::uint16_t, 2>& q) {
  const Vec2 p(static_cast<float>(q[0]) / 32767.0f - 1.0f,
               static_cast<float>(q[1]) / 32767.0f - 1.0f);
  Vec3 v(p.x, p.y, 1.0f - std::abs(p.x) - std::abs(p.y));
  const float t = std::max(-v.z, 0.0f);
  v.x += v.x >= 0.0f ? -t : t;
  v.y += v.y >= 0.0f ? -t : t;
  return glm::normalize(v);
}

}  // namespace

EntryLine entry_line(const Ilf& ilf, std::size_t e, float distance) {
  if (ilf.atlas != nullptr) return {ilf.atlas->texel_point(e), Vec3(0.0f, 0.0f, 1.0f)};
  const Layout& layout = ilf.layout;
  const auto [face, i, j] = layout.cell(e / layout.entries_per_cell());
  const auto in_cell = static_cast<int>(e % layout.entries_per_cell());
  const Vec3 dir = layout.bin_direction(face, in_cell % layout.dir_res, in_cell / layout.dir_res);
  return {layout.cell_center(face, i, j) + distance * dir, dir};
}

CaptureViews::PointFrame::PointFrame(const Bounds3& room) {
  if (room.empty()) return;
  origin = room.lo;
  step = glm::max(room.hi - room.lo, Vec3(1e-6f)) / 65535.0f;
}
std::array<std::uint16_t, 3> CaptureViews::PointFrame::encode(const Vec3& p) const {
  std::array<std::uint16_t, 3> q;
  for (int k = 0; k < 3; ++k)
    q[k] = static_cast<std::uint16_t>(
        std::lround(std::clamp((p[k] - origin[k]) / step[k], 0.0f, 65535.0f)));
  return q;
}
Vec3 CaptureViews::PointFrame::decode(const std::array<std::uint16_t, 3>& q) const {
  return origin + step * Vec3(q[0], q[1], q[2]);
}

CaptureViews::WallPoint::WallPoint(const PointFrame& frame, const Vec3& p, const Vec3& n)
    : at(frame.encode(p)), normal(encode_normal(n)) {
  set_rho(Rgb(1.0f));
}
Vec3 CaptureViews::WallPoint::unit_normal() const {
  return decode_normal(normal);
}
Rgb CaptureViews::WallPoint::rho() const {
  const std::array<float, 3> c = from_rgb9e5(albedo);
  return Rgb(c[0], c[1], c[2]);
}
void CaptureViews::WallPoint::set_rho(const Rgb& a) {
  albedo = to_rgb9e5(a.r, a.g, a.b);
}
UPoint CaptureViews::upoint(std::size_t i) const {
  const WallPoint& w = points_[i];
  return UPoint{w.position(frame_), w.hit() ? w.unit_normal() : Vec3(0.0f), 0.0f,
                w.hit() ? point_surface_[i] : -1};
}

CaptureViews::CaptureViews(const Ilf& ilf, const RenderScene& room, const EntryLinks& links,
                           int subsamples, std::size_t max_points) {
  const CaptureRecord& record = ilf.capture;
  check_capture_record(record);  // an Ilf made in code is held to what load_ilf checks
  const std::vector<std::vector<std::uint8_t>> masked = read_probes(record);
  if (probes_.empty()) return;  // nothing to replay: every entry reads the UPoints
  size_views(ilf);
  const std::vector<std::vector<std::uint8_t>> avoided = avoided_pixels(ilf, masked);
  const std::function<bool(int, const Vec3&)> reads_masked = [&](int probe, const Vec3& d) {
    const Probe& p = probes_[probe];
    return !masked[probe].empty() &&
           detail::touches(masked[probe], p.orientation, p.width, p.height, d);
  };
  frame_ = PointFrame(room.scene().bounds());
  shadow_offset_ = room.epsilon() + glm::length(frame_.step);  // in front of the wall it lies on
  trace_wall_points(room, subsamples, max_points);
  for (std::uint32_t pi = 0; pi < probes_.size(); ++pi)
    add_tiles(pi, kTile, kTile);

  // Each wall entry's views, chosen as ilf::build chose them, as bilinear taps.
  std::vector<Vec3> positions;
  for (const Probe& p : probes_)
    positions.push_back(p.position);
  if (ilf.atlas != nullptr) {
    atlas_views(*ilf.atlas, record, room, positions, avoided, reads_masked);
  } else {
    table_views(ilf, room, links, positions, avoided, reads_masked);
  }
}

std::vector<std::vector<std::uint8_t>> CaptureViews::read_probes(const CaptureRecord& record) {
  std::vector<std::vector<std::uint8_t>> masked;  // per probe: 1 where its mask marks a pixel
  for (const CapturedProbe& p : record.probes) {
    Probe probe;
    probe.position = p.position;
    probe.orientation = p.orientation;
    probe.width = p.width;
    probe.height = p.height;
    probe.offset = pixel_count_;
    pixel_count_ += p.pixel_count();
    probes_.push_back(probe);
    masked.push_back(masked_pixels(p.masked, p.pixel_count()));
  }
  return masked;
}

std::vector<std::vector<std::uint8_t>> CaptureViews::avoided_pixels(
    const Ilf& ilf, const std::vector<std::vector<std::uint8_t>>& masked) const {
  // The pixels build_ilf filled in over the lamps, which its views avoid where they can.
  std::vector<std::vector<std::uint8_t>> filled(probes_.size());
  tbb::parallel_for(std::size_t{0}, probes_.size(), [&](std::size_t i) {
    const Probe& p = probes_[i];
    filled[i] = detail::light_footprints(p.position, p.orientation, p.width, p.height, ilf.lights,
                                         ilf.capture.light_margin_pixels);
  });
  // Views avoid masked pixels as ilf::build's did (without_lights fills them in as a lamp's).
  for (std::size_t i = 0; i < probes_.size(); ++i) {
    if (masked[i].empty()) continue;
    if (filled[i].empty()) filled[i].assign(masked[i].size(), 0);
    for (std::size_t q = 0; q < masked[i].size(); ++q)
      filled[i][q] |= masked[i][q];
  }
  return filled;
}

void CaptureViews::trace_wall_points(const RenderScene& room, int subsamples,
                                     std::size_t max_points) {
  // Wall points: a subsamples² grid over each pixel, as the capture's jittered samples cover it
  // (pixel p's are [p·n², (p+1)·n²), row-major; a sample that meets nothing has surface -1).
  n_ = std::max(1, subsamples);
  while (n_ > 1 && pixel_count_ * static_cast<std::size_t>(n_) * n_ > max_points)
    --n_;
  const std::size_t per_pixel = static_cast<std::size_t>(n_) * n_;
  for (Probe& p : probes_)
    p.subsamples = n_, p.first_point = p.offset * per_pixel;
  if (room.scene().surfaces.size() > 32768)
    throw std::invalid_argument("capture views: more than 32768 surfaces");
  points_.assign(pixel_count_ * per_pixel, WallPoint{});
  point_surface_.assign(points_.size(), -1);
  tbb::parallel_for(std::size_t{0}, probes_.size(), [&](std::size_t pi) {
    const Probe& probe = probes_[pi];
    for (int y = 0; y < probe.height; ++y) {
      for (int x = 0; x < probe.width; ++x) {
        const std::size_t first =
            (probe.offset + static_cast<std::size_t>(y) * probe.width + x) * per_pixel;
        WallPoint* out = &points_[first];
        for (int j = 0; j < n_; ++j) {
          for (int i = 0; i < n_; ++i) {
            const Vec2 uv((x + (i + 0.5f) / n_) / probe.width,
                          (y + (j + 0.5f) / n_) / probe.height);
            const Vec3 dir = probe.orientation * latlong_direction(uv);
            const auto hit = room.intersect(Ray{probe.position, dir, 0.0f, INFINITY});
            if (!hit || hit->surface < 0) continue;
            out[j * n_ + i] =
                WallPoint(frame_, hit->p, glm::dot(hit->ng, dir) > 0.0f ? -hit->ng : hit->ng);
            point_surface_[first + static_cast<std::size_t>(j * n_ + i)] =
                static_cast<std::int16_t>(hit->surface);  // facing the probe
          }
        }
      }
    }
  });
}

void CaptureViews::table_views(const Ilf& ilf, const RenderScene& room, const EntryLinks& links,
                               std::span<const Vec3> positions,
                               std::span<const std::vector<std::uint8_t>> filled,
                               const std::function<bool(int, const Vec3&)>& reads_masked) {
  const int k = ilf.capture.views_per_entry;
  const float delta = detail::view_delta(ilf.layout.dir_res);
  const Layout& layout = ilf.layout;
  stride_ = k;
  views_.assign(3 * layout.entry_count * static_cast<std::size_t>(k), 0);
  std::vector<std::uint8_t> unseen(layout.entry_count, 0);  // written in parallel: bytes
  tbb::enumerable_thread_specific<std::vector<detail::ViewCandidate>> scratch;
  tbb::combinable<std::size_t> viewed;
  tbb::enumerable_thread_specific<std::vector<OwnPoint>> masked_only;
  tbb::parallel_for(std::size_t{0}, layout.cell_count(), [&](std::size_t cell) {
    const auto [face, ci, cj] = layout.cell(cell);
    const Vec3 x = layout.cell_center(face, ci, cj);
    std::array<detail::ProbeView, detail::kMaxViews> chosen;
    std::uint64_t rays = 0;
    for (int b = 0; b < layout.dir_res; ++b) {
      for (int a = 0; a < layout.dir_res; ++a) {
        const std::size_t e = layout.index(face, ci, cj, a, b);
        if (ilf.hits[e].kind != HitKind::Wall || !std::isfinite(links.distance(e))) continue;
        const Vec3 dir = layout.bin_direction(face, a, b);
        const Vec3 y = x + links.distance(e) * dir;
        const auto clean = [&](int i) {
          const Probe& p = probes_[i];
          return filled[i].empty() || !detail::touches(filled[i], p.orientation, p.width, p.height,
                                                       glm::normalize(y - p.position));
        };
        bool fallback = false;
        int m = detail::select_views(positions, room, y, dir, k, delta, scratch.local(), chosen,
                                     rays, clean, &fallback);
        // No probe sees y: the capture recorded the nearest probes' view along the line.
        const bool parallel = m == 0;
        if (parallel) {
          m = detail::select_parallel_views(positions, x, dir, k, scratch.local(), chosen);
          unseen[e] = 1;
        }
        if (fallback || parallel) {
          m = without_masked(chosen, m, [&](int p) {
            return reads_masked(p, parallel ? dir : glm::normalize(y - probes_[p].position));
          });
          // Only masked pixels see y: unmeasured, replayed at its own wall point below. (No
          // probe sees y and those along the line are masked: no views, the UPoints there.)
          if (m == 0 && !parallel) {
            if (const auto hit = room.intersect(Ray{x, dir, 0.0f, INFINITY}); hit) {
              const Vec3 n = glm::dot(hit->ng, dir) > 0.0f ? -hit->ng : hit->ng;
              masked_only.local().push_back({e, hit->p, n, hit->surface});
            }
          }
        }
        for (int t = 0; t < m; ++t)
          set_view(e * k + t, chosen[t].probe, chosen[t].weight);
        if (m > 0) ++viewed.local();
      }
    }
  });
  viewed_ = viewed.combine(std::plus<>());
  unseen_.assign((unseen.size() + 63) / 64, 0);
  for (std::size_t e = 0; e < unseen.size(); ++e) {
    if (unseen[e] == 0) continue;
    unseen_[e >> 6] |= std::uint64_t{1} << (e & 63);
    ++unseen_count_;
  }
  std::vector<OwnPoint> own;
  for (const std::vector<OwnPoint>& v : masked_only)
    own.insert(own.end(), v.begin(), v.end());
  std::sort(own.begin(), own.end(),
            [](const OwnPoint& a, const OwnPoint& b) { return a.entry < b.entry; });
  masked_ = own.size();
  own_views(own, true);
}

void CaptureViews::add_tiles(std::uint32_t pi, int tile_w, int tile_h) {
  const Probe& probe = probes_[pi];
  const std::size_t per_pixel = static_cast<std::size_t>(probe.subsamples) * probe.subsamples;
  for (int ty = 0; ty < probe.height; ty += tile_h) {
    for (int tx = 0; tx < probe.width; tx += tile_w) {
      Tile t;
      t.probe = pi;
      t.x0 = static_cast<std::uint16_t>(tx);
      t.y0 = static_cast<std::uint16_t>(ty);
      t.x1 = static_cast<std::uint16_t>(std::min(tx + tile_w, probe.width));
      t.y1 = static_cast<std::uint16_t>(std::min(ty + tile_h, probe.height));
      Bounds3 box;
      for (int y = t.y0; y < t.y1; ++y) {
        const std::size_t row = static_cast<std::size_t>(y) * probe.width;
        for (std::size_t i = probe.first_point + (row + t.x0) * per_pixel;
             i < probe.first_point + (row + t.x1) * per_pixel; ++i)
          if (points_[i].hit()) box.extend(points_[i].position(frame_));
      }
      if (!box.empty()) {
        t.center = 0.5f * (box.lo + box.hi);
        t.radius = 0.5f * glm::length(box.hi - box.lo);
      }
      tiles_.push_back(t);
    }
  }
}

void CaptureViews::size_views(const Ilf& ilf) {
  // Rows of own points, one entry (texel) a pixel, in up to two runs (own_views): an atlas's
  // texels without views and beside their views, a table's entries only masked pixels see.
  const std::uint64_t count = probes_.size() + ilf.sample_count() / kOwnRow + 2;
  if (count >= kOwnProbe) {
    char message[120];
    std::snprintf(message, sizeof message,
                  "capture views: %llu probes and rows of own points cannot be indexed in 12 bits",
                  static_cast<unsigned long long>(count));
    throw std::invalid_argument(message);
  }
}

void CaptureViews::set_view(std::size_t slot, int probe, float weight) {
  const auto w = static_cast<std::uint32_t>(
      std::max(1L, std::lround(static_cast<float>(kWeightOne) * std::clamp(weight, 0.0f, 1.0f))));
  set_view_bits(slot, pack({static_cast<std::uint32_t>(probe), w}));
}

void CaptureViews::atlas_views(const SurfaceAtlas& atlas, const CaptureRecord& record,
                               const RenderScene& room, std::span<const Vec3> positions,
                               std::span<const std::vector<std::uint8_t>> filled,
                               const std::function<bool(int, const Vec3&)>& reads_masked) {
  const int k = record.views_per_entry;
  const float exponent = record.footprint_exponent;
  std::vector<int> heights;
  for (const Probe& p : probes_)
    heights.push_back(p.height);
  const auto clean = [&](int i, const Vec3& d) {
    const Probe& p = probes_[i];
    return filled[i].empty() || !detail::touches(filled[i], p.orientation, p.width, p.height, d);
  };
  stride_ = k;
  views_.assign(3 * atlas.texel_count() * static_cast<std::size_t>(k), 0);
  tbb::enumerable_thread_specific<std::vector<detail::TexelCandidate>> scratch;
  tbb::combinable<std::size_t> viewed, masked_only;
  tbb::parallel_for(std::size_t{0}, atlas.charts.size(), [&](std::size_t ci) {
    const AtlasChart& c = atlas.charts[ci];
    std::array<detail::ProbeView, detail::kMaxViews> chosen;
    std::uint64_t rays = 0;
    for (std::uint32_t j = 0; j < c.nv; ++j) {
      for (std::uint32_t i = 0; i < c.nu; ++i) {
        const std::uint64_t t = c.first + static_cast<std::uint64_t>(j) * c.nu + i;
        if (atlas.views[t] == 0) continue;  // unread, or a hole the build filled
        const Vec3 y = c.texel_point(i, j);
        bool clean_views = false;
        int m = detail::select_texel_views(positions, heights, room, y, c.normal, k, exponent,
                                           scratch.local(), chosen, rays, clean, &clean_views);
        if (!clean_views && m > 0) {
          m = without_masked(
              chosen, m, [&](int p) { return reads_masked(p, glm::normalize(y - positions[p])); });
          // Only masked pixels see y: unmeasured, replayed at its own wall point below.
          if (m == 0) ++masked_only.local();
        }
        for (int q = 0; q < m; ++q)
          set_view(t * k + q, chosen[q].probe, chosen[q].weight);
        if (m > 0) ++viewed.local();
      }
    }
  });
  viewed_ = viewed.combine(std::plus<>());
  masked_ = masked_only.combine(std::plus<>());
  std::vector<OwnPoint> own, beside;  // texels without views; with views
  for (std::uint64_t t = 0; t < atlas.texel_count(); ++t) {
    if (!(atlas.flags[t] & kTexelRead)) continue;
    const AtlasChart& c = atlas.charts[atlas.chart_of(t)];
    // Facing as modelled, as the UPoints do: the build turns a chart no probe sees towards
    // the capture region, which is its inside for an object's far side.
    const Vec3 modelled = glm::normalize(glm::cross(c.e1, c.e2));
    (used(view_bits(t * k)) ? beside : own)
        .push_back({t, atlas.texel_point(t), modelled, c.surface});
  }
  points_.reserve(points_.size() + own.size() + beside.size());  // exactly, as own_views
  own_views(own, true);
  own_pixel_.assign(atlas.texel_count(), kNoPixel);
  own_views(beside, false);
}

void CaptureViews::own_views(std::span<const OwnPoint> points, bool as_view) {
  // Rows of at most kOwnRow "pixels", one wall point each.
  constexpr std::size_t kRow = kOwnRow;
  if (as_view) own_first_pixel_ = pixel_count_;     // own_'s rows follow each other
  points_.reserve(points_.size() + points.size());  // exactly: growing would double the points
  point_surface_.reserve(point_surface_.size() + points.size());
  for (std::size_t begin = 0; begin < points.size(); begin += kRow) {
    const std::size_t count = std::min(kRow, points.size() - begin);
    Probe row;
    row.width = static_cast<int>(count);
    row.height = 1;
    row.subsamples = 1;
    row.offset = pixel_count_;
    row.first_point = points_.size();
    const auto index = static_cast<std::uint32_t>(probes_.size());
    for (std::size_t x = 0; x < count; ++x) {
      const OwnPoint& o = points[begin + x];
      const std::uint64_t t = o.entry;
      points_.emplace_back(frame_, o.position, o.normal);
      point_surface_.push_back(static_cast<std::int16_t>(o.surface));
      if (!as_view) {
        if (pixel_count_ + x < kNoPixel) {
          own_pixel_[t] = static_cast<std::uint32_t>(pixel_count_ + x);
          ++own_points_;
        }
        continue;
      }
      set_view_bits(t * stride_, pack({kOwnProbe, kWeightOne}));
      own_.push_back(t);
    }
    pixel_count_ += count;
    probes_.push_back(row);
    // Neighbouring texels of a chart lie side by side: 64 to a tile, as 8 × 8 probe pixels.
    add_tiles(index, kTile * kTile, 1);
  }
}

void CaptureViews::link_upoints(std::span<const UPoint> upoints) {
  if (upoints.size() > 65536)
    throw std::invalid_argument("CaptureViews: more than 65536 UPoints to link to");
  if (point_surface_.size() != points_.size())
    throw std::logic_error("CaptureViews::link_upoints after drop_point_links");
  pixel_begin_.assign(1, 0);
  pixel_upoint_.clear();
  pixel_weight_.clear();
  point_links_.assign(points_.size(), PointLinks{});
  // Probe by probe (a probe's pixels' points are contiguous), so that the full-size links in
  // flight stay one probe's, not every wall point's (80 MB at the studio's 2.5 M points).
  std::vector<UPoint> chunk;
  for (const Probe& probe : probes_) {
    const std::size_t per_pixel = static_cast<std::size_t>(probe.subsamples) * probe.subsamples;
    const float share = 1.0f / static_cast<float>(per_pixel);
    const std::size_t pixels = static_cast<std::size_t>(probe.width) * probe.height;
    chunk.clear();
    for (std::size_t i = probe.first_point; i < probe.first_point + pixels * per_pixel; ++i)
      chunk.push_back(upoint(i));
    const std::vector<PointLink> links = link_points(chunk, upoints);
    for (std::size_t i = 0; i < links.size(); ++i) {
      PointLinks& kept = point_links_[probe.first_point + i];
      for (int s = 0; s < kLinks; ++s) {
        kept.upoint[s] = static_cast<std::uint16_t>(links[i].upoint[s]);
        kept.weight[s] = links[i].weight[s];
      }
    }
    for (std::size_t p = 0; p < pixels; ++p) {
      const std::size_t first = pixel_upoint_.size();
      for (std::size_t i = p * per_pixel; i < (p + 1) * per_pixel; ++i) {
        for (int s = 0; s < kLinks; ++s) {
          const float w = links[i].weight[s];
          if (!(w > 0.0f)) continue;
          const std::uint32_t u = links[i].upoint[s];
          const auto it = std::find(pixel_upoint_.begin() + static_cast<std::ptrdiff_t>(first),
                                    pixel_upoint_.end(), u);
          if (it != pixel_upoint_.end()) {
            pixel_weight_[static_cast<std::size_t>(it - pixel_upoint_.begin())] += share * w;
          } else {
            pixel_upoint_.push_back(u);
            pixel_weight_.push_back(share * w);
          }
        }
      }
      pixel_begin_.push_back(static_cast<std::uint32_t>(pixel_upoint_.size()));
    }
  }
}

void CaptureViews::set_albedo(std::span<const Rgb> albedo) {
  if (point_links_.size() != points_.size())
    throw std::logic_error("CaptureViews::set_albedo: the wall points are not linked");
  for (const Probe& probe : probes_) {
    const std::size_t per_pixel = static_cast<std::size_t>(probe.subsamples) * probe.subsamples;
    const std::size_t end =
        probe.first_point + static_cast<std::size_t>(probe.width) * probe.height * per_pixel;
    for (std::size_t i = probe.first_point; i < end; ++i) {
      Rgb rho(0.0f);
      for (int s = 0; s < kLinks; ++s) {
        const PointLinks& l = point_links_[i];
        if (l.weight[s] > 0.0f) rho += l.weight[s] * albedo[l.upoint[s]];
      }
      points_[i].set_rho(rho);
    }
  }
}

void CaptureViews::drop_point_links() {
  std::vector<PointLinks>().swap(point_links_);  // `= {}` would keep the capacity
  std::vector<std::int16_t>().swap(point_surface_);
}

std::vector<Rgb> CaptureViews::gather(std::span<const Rgb> field) const {
  std::vector<Rgb> out(pixel_count_, Rgb(0.0f));
  if (pixel_begin_.size() != pixel_count_ + 1) return out;
  tbb::parallel_for(std::size_t{0}, pixel_count_, [&](std::size_t p) {
    Rgb sum(0.0f);
    for (std::uint32_t i = pixel_begin_[p]; i < pixel_begin_[p + 1]; ++i)
      sum += pixel_weight_[i] * field[pixel_upoint_[i]];
    out[p] = sum;
  });
  return out;
}

std::vector<Rgb> CaptureViews::first_bounce(const Light& light, const RenderScene& room,
                                            int light_samples, std::uint64_t seed,
                                            DirectStats* stats) const {
  std::vector<Rgb> out(pixel_count_, Rgb(0.0f));
  if (empty()) return out;
  const Rgb emission = is_finite(light.emission) ? glm::max(light.emission, Rgb(0.0f)) : Rgb(0.0f);
  const float scale = 1.0f / kPi;
  tbb::combinable<DirectStats> local;
  const IrradianceFactor factor(light);
  tbb::parallel_for(std::size_t{0}, tiles_.size(), [&](std::size_t ti) {
    const Tile& t = tiles_[ti];
    const Probe& probe = probes_[t.probe];
    const int n = probe.subsamples;
    const std::size_t per_pixel = static_cast<std::size_t>(n) * n;
    DirectStats& st = local.local();
    const std::size_t pixels = static_cast<std::size_t>(t.x1 - t.x0) * (t.y1 - t.y0);
    if (t.radius < 0.0f || !may_reach(light, t.center, t.radius)) {
      st.skipped += pixels;
      return;
    }
    for (int y = t.y0; y < t.y1; ++y) {
      for (int x = t.x0; x < t.x1; ++x) {
        const std::size_t local_pixel = static_cast<std::size_t>(y) * probe.width + x;
        const std::size_t p = probe.offset + local_pixel;
        // The four corner samples first; where they agree (inside or outside a pool, away
        // from its edge) their mean is the pixel's, else every sample counts.
        const std::size_t first = probe.first_point + local_pixel * per_pixel;
        Rgb sum(0.0f);
        float best = 0.0f;
        std::size_t from = 0;
        const auto add = [&](std::size_t i) {
          const WallPoint& u = points_[i];
          if (!u.hit()) return 0.0f;
          const float f = factor(u.position(frame_), u.unit_normal());
          if (!(f > 0.0f) || !std::isfinite(f)) return 0.0f;
          sum += f * u.rho();
          if (f > best) best = f, from = i;
          return f;
        };
        float weight = 1.0f / static_cast<float>(per_pixel);
        if (n >= 4) {
          const std::size_t last = static_cast<std::size_t>(n - 1);
          const std::array<std::size_t, 4> corners = {first, first + last, first + last * n,
                                                      first + last * n + last};
          float lo = INFINITY, hi = 0.0f;
          for (const std::size_t i : corners) {
            const float f = add(i);
            lo = std::min(lo, f), hi = std::max(hi, f);
          }
          // Four dark corners can frame a pool seen at a grazing angle: dark only if the light
          // cannot reach the ball around them.
          const auto dark = [&] {
            Bounds3 box;
            for (const std::size_t i : corners)
              if (points_[i].hit()) box.extend(points_[i].position(frame_));
            return !box.empty() &&
                   !may_reach(light, 0.5f * (box.lo + box.hi), 0.5f * glm::length(box.hi - box.lo));
          };
          if (hi - lo <= kSmooth * hi && (hi > 0.0f || dark())) {
            weight = 0.25f;
          } else {
            sum = Rgb(0.0f);
            for (std::size_t i = first; i < first + per_pixel; ++i)
              add(i);
          }
        } else {
          for (std::size_t i = first; i < first + per_pixel; ++i)
            add(i);
        }
        if (!(best > 0.0f)) {
          ++st.skipped;
          continue;
        }
        ++st.lit;
        Rng rng(seed, Rng::mix(p));
        const WallPoint& u = points_[from];
        const float v =
            visible_fraction(light, u.position(frame_) + shadow_offset_ * u.unit_normal(), room,
                             light_samples, rng, st.rays);
        out[p] = (scale * weight * v) * emission * sum;
      }
    }
  });
  if (stats != nullptr) {
    *stats = {};
    local.combine_each([&](const DirectStats& s) {
      stats->rays += s.rays;
      stats->lit += s.lit;
      stats->skipped += s.skipped;
    });
  }
  return out;
}

template <std::size_t N>
std::array<Rgb, N> CaptureViews::blend_fields(const std::array<std::span<const Rgb>, N>& fields,
                                              std::size_t e, const EntryLine& line) const {
  std::array<Rgb, N> out;
  out.fill(Rgb(0.0f));
  float wsum = 0.0f;
  for (int t = 0; t < stride_; ++t) {
    const std::uint32_t bits = view_bits(e * stride_ + t);
    if (!used(bits)) break;
    const View v = unpack(bits);
    if (v.probe == kOwnProbe) {  // the entry's only view
      const auto k =
          static_cast<std::size_t>(std::lower_bound(own_.begin(), own_.end(), e) - own_.begin());
      for (std::size_t f = 0; f < N; ++f)
        out[f] = fields[f][own_first_pixel_ + k];
      return out;
    }
    const Probe& probe = probes_[v.probe];
    // As ilf::build looked: along the line where no probe saw the wall (unseen()).
    const Vec3 d = unseen(e) ? line.dir : glm::normalize(line.wall - probe.position);
    const LatLongTaps taps = latlong_taps(probe.orientation, probe.width, probe.height, d);
    const float w = static_cast<float>(v.weight);
    for (std::size_t f = 0; f < N; ++f) {
      const Rgb* p = fields[f].data() + probe.offset;
      out[f] += w * (taps.weight[0] * p[taps.pixel[0]] + taps.weight[1] * p[taps.pixel[1]] +
                     taps.weight[2] * p[taps.pixel[2]] + taps.weight[3] * p[taps.pixel[3]]);
    }
    wsum += w;
  }
  if (wsum > 0.0f)
    for (Rgb& o : out)
      o /= wsum;
  return out;
}

Rgb CaptureViews::blend(std::span<const Rgb> pixels, std::size_t e, const EntryLine& line) const {
  return blend_fields<1>({pixels}, e, line)[0];
}

std::array<Rgb, 2> CaptureViews::blend(std::span<const Rgb> a, std::span<const Rgb> b,
                                       std::size_t e, const EntryLine& line) const {
  return blend_fields<2>({a, b}, e, line);
}

}  // namespace tilf::ilf
