#include <tilf/ilf/build.hpp>
#include <tilf/render/render_scene.hpp>

#include "probe_views.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <numeric>
#include <stdexcept>

namespace tilf::ilf {
namespace {

using detail::FilledProbe;
using detail::ViewCandidate;
using detail::without_lights;

struct Counters {
  std::size_t wall = 0, light = 0, empty = 0, unseen = 0, filled = 0, masked = 0;
  std::uint64_t rays = 0;
};

class EntryGather {
 public:
  EntryGather(std::span<const FilledProbe> probes, const RenderScene& scene, int k, float delta)
      : probes_(probes), scene_(scene), k_(k), delta_(delta) {
    for (const FilledProbe& p : probes)
      positions_.push_back(p.probe.position);
  }

  // Radiance of the line ending at y, seen along dir, from the probes that see y, preferring
  // those whose lookup blends no filled-in pixel; filled: no such probe sees y; masked: and
  // every view used reads pixels a probe's mask marks unmeasured (only those see y).
  bool at_point(const Vec3& y, const Vec3& dir, Rgb& out, bool& filled, bool& masked,
                std::vector<ViewCandidate>& cand, Counters& c) const {
    std::array<detail::ProbeView, detail::kMaxViews> views;
    const auto clean = [&](int i) {
      const LightProbe& p = probes_[i].probe;
      return !detail::touches(probes_[i].filled, p.orientation, p.image.width, p.image.height,
                              glm::normalize(y - p.position));
    };
    const int n = detail::select_views(positions_, scene_, y, dir, k_, delta_, cand, views, c.rays,
                                       clean, &filled);
    if (n == 0) return false;
    out = Rgb(0.0f);
    masked = filled;
    for (int t = 0; t < n; ++t) {
      const LightProbe& p = probes_[views[t].probe].probe;
      const Vec3 d = glm::normalize(y - p.position);
      out += views[t].weight * p.radiance(d);
      masked = masked && detail::reads_masked(p, d);
    }
    return true;
  }

  // Nearest parallel probe rays to the line through x along dir.
  Rgb along_line(const Vec3& x, const Vec3& dir, std::vector<ViewCandidate>& cand) const {
    std::array<detail::ProbeView, detail::kMaxViews> views;
    const int n = detail::select_parallel_views(positions_, x, dir, k_, cand, views);
    Rgb sum(0.0f);
    for (int t = 0; t < n; ++t)
      sum += views[t].weight * probes_[views[t].probe].probe.radiance(dir);
    return sum;
  }

 private:
  std::span<const FilledProbe> probes_;
  std::vector<Vec3> positions_;
  const RenderScene& scene_;
  int k_;
  float delta_;
};

// The probes' geometry and masks and the options their views were chosen with, so that DCP
// can replay the capture's views (capture_views.hpp).
CaptureRecord capture_record(std::span<const LightProbe> probes, int views_per_entry,
                             float footprint_exponent, float light_margin_pixels) {
  CaptureRecord r;
  for (const LightProbe& p : probes)
    r.probes.push_back(
        {p.position, p.orientation, p.image.width, p.image.height, masked_runs(p.valid)});
  r.views_per_entry = std::clamp(views_per_entry, 1, detail::kMaxViews);
  r.footprint_exponent = footprint_exponent;
  r.light_margin_pixels = light_margin_pixels;
  check_capture_record(r);  // what a reader of the file will insist on
  return r;
}

void validate(std::span<const LightProbe> probes, const Scene& room) {
  if (probes.empty()) throw std::invalid_argument("ILF build: no probes");
  for (const LightProbe& p : probes) {
    const std::string name = "probe " + std::to_string(p.id);
    if (p.image.height <= 0 || p.image.height > kMaxProbeHeight ||
        p.image.width != 2 * p.image.height) {
      throw std::invalid_argument(name + ": image must be lat-long with width = 2 x height ≤ " +
                                  std::to_string(2 * kMaxProbeHeight));
    }
    if (!room.capture_region.contains(p.position))
      throw std::invalid_argument(name + ": outside the capture region");
    if (!p.valid.empty() && p.valid.size() != p.image.size())
      throw std::invalid_argument(name + ": mask has " + std::to_string(p.valid.size()) +
                                  " pixels, its image " + std::to_string(p.image.size()));
  }
}

// The atlas representation (surface_atlas.hpp): the probes fused on the room's surfaces.
void build_atlas(std::span<const LightProbe> probes, const Scene& room, const BuildOptions& options,
                 Ilf& ilf, BuildReport* report) {
  AtlasReport ar;
  AtlasOptions atlas = options.atlas;
  if (atlas.progress == nullptr) atlas.progress = options.progress;
  ilf.atlas = std::make_shared<const SurfaceAtlas>(
      build_surface_atlas(probes, room, ilf.lights, atlas, &ar));
  ilf.provenance = {{"probes", probes.size()},
                    {"representation", "atlas"},
                    {"scene", room.name},
                    {"build_seconds", ar.seconds},
                    {"atlas",
                     {{"charts", ar.charts},
                      {"texels", ar.texels},
                      {"read", ar.read_texels},
                      {"measured", ar.measured},
                      {"lamp_only", ar.lamp_only},
                      {"masked_only", ar.masked_only},
                      {"filled", ar.filled},
                      {"outlier_views", ar.outlier_views},
                      {"texel_m", {ar.texel_min, ar.texel_median, ar.texel_max}}}}};
  if (report != nullptr) {
    *report = {};
    report->seconds = ar.seconds;
    report->rays = ar.rays;
    report->atlas = ar;
  }
}

struct Cell {
  int face, i, j;
};

// Every entry of one cell: its line traced against the room (the hit map) and its value
// gathered from the probes that saw its wall point, or along its line where none did.
void trace_cell(Ilf& ilf, const Cell& cell, const RenderScene& scene, const EntryGather& gather,
                std::vector<ViewCandidate>& cand, Counters& c) {
  const Vec3 x = ilf.layout.cell_center(cell.face, cell.i, cell.j);
  for (int b = 0; b < ilf.layout.dir_res; ++b) {
    for (int a = 0; a < ilf.layout.dir_res; ++a) {
      const std::size_t e = ilf.layout.index(cell.face, cell.i, cell.j, a, b);
      const Vec3 dir = ilf.layout.bin_direction(cell.face, a, b);
      ++c.rays;
      const auto hit = scene.intersect(Ray{x, dir, 0.0f, INFINITY});
      HitRecord& h = ilf.hits[e];
      Rgb value;
      if (hit) {
        h.distance = hit->t;
        h.kind = hit->light >= 0 ? HitKind::Light : HitKind::Wall;
        h.surface = hit->surface;
        h.light = static_cast<std::int16_t>(hit->light);
        (h.kind == HitKind::Light ? c.light : c.wall) += 1;
        bool filled = false, masked = false;
        if (gather.at_point(hit->p, dir, value, filled, masked, cand, c)) {
          if (filled) h.flags |= kHitFilled, ++c.filled;
          if (masked) ++c.masked;
        } else {
          ++c.unseen;
          value = gather.along_line(x, dir, cand);
        }
      } else {
        ++c.empty;
        value = gather.along_line(x, dir, cand);
      }
      ilf.table[e] = is_finite(value) ? glm::max(value, Rgb(0.0f)) : Rgb(0.0f);
    }
  }
}

// Every cell traced in parallel; the per-thread counters summed.
Counters trace_cells(Ilf& ilf, const RenderScene& scene, const EntryGather& gather,
                     Progress* progress) {
  std::vector<Cell> cells;
  for (int f = 0; f < kFaceCount; ++f) {
    for (int j = 0; j < ilf.layout.cells[f].y; ++j) {
      for (int i = 0; i < ilf.layout.cells[f].x; ++i)
        cells.push_back({f, i, j});
    }
  }
  tbb::enumerable_thread_specific<Counters> counters;
  tbb::enumerable_thread_specific<std::vector<ViewCandidate>> scratch;
  if (progress != nullptr) progress->expect(cells.size());
  tbb::parallel_for(std::size_t{0}, cells.size(), [&](std::size_t ci) {
    trace_cell(ilf, cells[ci], scene, gather, scratch.local(), counters.local());
    if (progress != nullptr) progress->advance();
  });
  Counters total;
  for (const Counters& c : counters) {
    total.wall += c.wall;
    total.light += c.light;
    total.empty += c.empty;
    total.unseen += c.unseen;
    total.filled += c.filled;
    total.masked += c.masked;
    total.rays += c.rays;
  }
  return total;
}

}  // namespace

Ilf build_ilf(std::span<const LightProbe> probes, const Scene& room,
              std::vector<Light> light_models, const BuildOptions& options, BuildReport* report) {
  validate(probes, room);
  const auto t0 = std::chrono::steady_clock::now();
  Ilf ilf;
  ilf.layout = Layout::make(room.capture_region, options.face_res, options.dir_res);
  ilf.lights = std::move(light_models);
  ilf.scene_hash = room.source_hash;
  if (options.representation == Representation::Atlas) {
    const AtlasOptions& a = options.atlas;
    ilf.capture =
        capture_record(probes, a.views_per_texel, a.footprint_exponent, a.light_margin_pixels);
    build_atlas(probes, room, options, ilf, report);
    return ilf;
  }
  const int views_per_entry = std::clamp(options.probes_per_entry, 1, detail::kMaxViews);
  ilf.capture = capture_record(probes, views_per_entry, CaptureRecord{}.footprint_exponent,
                               options.light_margin_pixels);  // an atlas's option, unused here
  ilf.table.assign(ilf.layout.entry_count, Rgb(0.0f));
  ilf.hits.assign(ilf.layout.entry_count, HitRecord{});

  Scene geometry = room;  // the room's surfaces with the fitted light models as emitters
  geometry.lights = ilf.lights;
  const EmbreeDevice device;
  const RenderScene scene(device, std::move(geometry));
  std::vector<FilledProbe> indirect;
  indirect.reserve(probes.size());
  for (const LightProbe& p : probes)
    indirect.push_back(without_lights(p, ilf.lights, options.light_margin_pixels));
  const EntryGather gather(indirect, scene, views_per_entry, detail::view_delta(options.dir_res));
  const Counters total = trace_cells(ilf, scene, gather, options.progress);

  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  ilf.provenance = {{"probes", probes.size()},
                    {"representation", "table"},
                    {"face_res", options.face_res},
                    {"dir_res", options.dir_res},
                    {"scene", room.name},
                    {"build_seconds", secs},
                    {"entries",
                     {{"wall", total.wall},
                      {"light", total.light},
                      {"empty", total.empty},
                      {"unseen", total.unseen},
                      {"filled", total.filled},
                      {"masked", total.masked}}}};
  if (report != nullptr) {
    *report = {};
    report->seconds = secs;
    report->wall_entries = total.wall;
    report->light_entries = total.light;
    report->empty_entries = total.empty;
    report->unseen_entries = total.unseen;
    report->filled_entries = total.filled;
    report->masked_entries = total.masked;
    report->rays = total.rays;
  }
  return ilf;
}

}  // namespace tilf::ilf
