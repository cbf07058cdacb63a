// Static ILF accuracy at held-out points (DESIGN.md §4, §6): the 4D table against the surface
// atlas, each read through slice_at between the probes, beside the noise floor.
//
// Run: build/release/tests/bench/bench_ilf_accuracy [--rooms simple-room,uneven-room,studio]
//      [--grid 6x2x6] [--res 64x32] [--spp 256] [--truth-spp 2048] [--points 10]
//      [--probe-counts [--sweep-room simple-room]] [--csv out/ilf-accuracy.csv]
//      [--mask-models] [--per-point] [--diagnose] (--help for the rest)
//
// For each room: probes path-traced on a grid over the capture region (seed 1), the static ILF
// built from them twice (build_static_ilf: SLF, then Representation::Table and ::Atlas), and
// `--points` held-out points drawn from a seeded generator inside the capture region, each at
// least `--min-spacing` grid cells (per-axis normalised distance) from every probe of every
// grid it is judged with, and clear of the geometry. At each point a lat-long ground truth is
// path-traced at --truth-spp (seed 2), and again with seed 3: the noise floor. The ILF is read
// there through slice_at(…, draw_lights = false) at --slice-ss times the comparison
// resolution per axis (slice_at then calls Ilf::lookup with include_lights = true: the table's
// light entries and, for the atlas, the light models themselves stay in), and both sides are
// box-filtered to --compare (32x16) and compared on luminance, leaving out the pixels that
// see a light emitter of the scene directly (any of 8x8 directions across the pixel meeting
// the emitter, widened by the directions' spacing so that a lamp grazing the pixel counts,
// unoccluded; dilated by --lamp-margin pixels): direct light comes from the light models, not
// the ILF. --mask-models also leaves out the pixels that see one of SLF's light
// models (a spurious one is otherwise judged). Per room, averaged over the points: relative
// L1 (Σ|p−g|/Σg over the pixels), MAPE and RMSE/max (ilf::compare, DESIGN.md §6) and NRMSE,
// for the table, the atlas, a single probe rendered at the point with the probes' spp (the
// probe noise: what a perfect interpolator of one noisy probe would score) and the noise
// floor; with build seconds (BuildReport; "+SLF": build_static_ilf's wall time) and memory
// (table: entries and hit records; atlas: AtlasReport::bytes). --probe-counts adds the error
// against probe count on one room (both representations, the same held-out points and ground
// truths). --csv writes every row as CSV.
//
// Probe spp: at the default 256 the table's error is its own (simple-room rel L1 0.137 at 256
// spp, 0.127 at 1024), but a fair part of the atlas's is probe noise (0.065 at 256, 0.055 at
// 1024, noise floor 0.045): --spp 1024 for the atlas's own error, at ~4x the probes' time.
// Default run: about 8 min on 2 cores (three rooms); --probe-counts on simple-room: ~4 min.
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/render/latlong.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <optional>
#include <span>
#include <sstream>
#include <string>
#include <vector>

namespace {

using namespace tilf;
using Grid = std::array<int, 3>;

struct Settings {
  Grid grid{6, 2, 6};
  int width = 64, height = 32;  // probes and ground truths
  int spp = 256, truth_spp = 2048;
  int compare_width = 32, compare_height = 16;
  int slice_ss = 4;
  int points = 10;
  std::uint64_t seed = 1;
  float min_spacing = 0.3f;  // grid cells
  int lamp_margin = 0;       // comparison pixels
  int face_res = 32, dir_res = 32;
};

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

Grid parse_grid(const std::string& s) {
  Grid g{0, 0, 0};
  if (std::sscanf(s.c_str(), "%dx%dx%d", &g[0], &g[1], &g[2]) != 3 || g[0] <= 0 || g[1] <= 0 ||
      g[2] <= 0)
    throw std::invalid_argument("bad grid '" + s + "' (want NXxNYxNZ)");
  return g;
}

std::string grid_name(const Grid& g) {
  return std::to_string(g[0]) + "x" + std::to_string(g[1]) + "x" + std::to_string(g[2]);
}

std::vector<std::string> split(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream list(s);
  for (std::string item; std::getline(list, item, ',');)
    if (!item.empty()) out.push_back(item);
  return out;
}

// Box filter by whole factors (width and height must divide).
Image downsample(const Image& in, int w, int h) {
  if (in.width % w != 0 || in.height % h != 0)
    throw std::invalid_argument("downsample: " + std::to_string(in.width) + "x" +
                                std::to_string(in.height) + " is not a multiple of " +
                                std::to_string(w) + "x" + std::to_string(h));
  const int fx = in.width / w, fy = in.height / h;
  Image out(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Rgb sum(0.0f);
      for (int j = 0; j < fy; ++j)
        for (int i = 0; i < fx; ++i)
          sum += in.at(x * fx + i, y * fy + j);
      out.at(x, y) = sum / static_cast<float>(fx * fy);
    }
  }
  return out;
}

// Comparison pixels (w x h, lat-long) any of whose kSub x kSub directions satisfies sees(dir).
constexpr int kSub = 8;
template <class Sees>
std::vector<bool> pixels_seeing(int w, int h, const Sees& sees) {
  std::vector<bool> out(static_cast<std::size_t>(w) * h, false);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int k = 0; k < kSub * kSub && !out[static_cast<std::size_t>(y) * w + x]; ++k) {
        const Vec2 uv((x + (k % kSub + 0.5f) / kSub) / w, (y + (k / kSub + 0.5f) / kSub) / h);
        if (sees(latlong_direction(uv))) out[static_cast<std::size_t>(y) * w + x] = true;
      }
  return out;
}

// The pixels that see one of the lights unoccluded, even by a sliver: each emitter is widened
// by the angular half-diagonal of pixels_seeing's sub-directions (times 1.5), so that a small
// lamp that only grazes a pixel between two sub-directions is still found. Occluded: the room's
// geometry (not an emitter) meets the ray before the widened emitter.
std::vector<bool> light_pixels(std::span<const Light> lights, const RenderScene& scene,
                               const Vec3& at, int w, int h) {
  const float du = 2.0f * kPi / static_cast<float>(w * kSub),
              dv = kPi / static_cast<float>(h * kSub);
  const float spread = 1.5f * 0.5f * std::hypot(du, dv);  // radians
  std::vector<Light> wide;
  for (const Light& l : lights) {
    Light c = l;
    if (l.type == LightType::Rect) {
      const float d = glm::length(l.position - at) + 0.5f * std::hypot(l.width, l.height);
      c.width += 2.0f * d * spread, c.height += 2.0f * d * spread;
    } else {
      c.radius += (glm::length(l.position - at) + l.radius) * spread;
    }
    wide.push_back(c);
  }
  if (wide.empty()) return std::vector<bool>(static_cast<std::size_t>(w) * h, false);
  return pixels_seeing(w, h, [&](const Vec3& d) {
    const auto hit = scene.intersect(Ray{at, d});
    const float wall = hit && hit->light < 0 ? hit->t : INFINITY;
    for (const Light& l : wide)
      if (intersect_emitter(l, Ray{at, d}) < wall + 1e-3f) return true;
    return false;
  });
}

// The pixels that see a light emitter of the scene.
std::vector<bool> emitter_pixels(const RenderScene& scene, const Vec3& at, int w, int h) {
  return light_pixels(scene.scene().lights, scene, at, w, h);
}

// The pixels that see one of the ILF's light models (what Ilf::lookup(…, include_lights =
// true) draws from the models).
std::vector<bool> model_pixels(const ilf::Ilf& f, const RenderScene& scene, const Vec3& at, int w,
                               int h) {
  std::vector<Light> on;
  for (const Light& l : f.lights)
    if (l.on) on.push_back(l);
  return light_pixels(on, scene, at, w, h);
}

// keep[i] false for the flagged pixels and those within `margin` of them (azimuth wraps).
void leave_out(std::vector<bool>& keep, const std::vector<bool>& flagged, int w, int h,
               int margin) {
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      for (int dy = -margin; dy <= margin; ++dy)
        for (int dx = -margin; dx <= margin; ++dx) {
          const int yy = y + dy, xx = ((x + dx) % w + w) % w;
          if (yy >= 0 && yy < h && flagged[static_cast<std::size_t>(yy) * w + xx])
            keep[static_cast<std::size_t>(y) * w + x] = false;
        }
}

struct Score {
  double rel_l1 = 0, mape = 0, rmse_max = 0, nrmse = 0;
  std::size_t non_finite = 0;  // predicted pixels (kept ones) that are not finite

  Score& operator+=(const Score& o) {
    rel_l1 += o.rel_l1, mape += o.mape, rmse_max += o.rmse_max, nrmse += o.nrmse;
    non_finite += o.non_finite;
    return *this;
  }
  Score scaled(double k) const {
    Score s = *this;
    s.rel_l1 *= k, s.mape *= k, s.rmse_max *= k, s.nrmse *= k;
    return s;
  }
};

Score score(const Image& pred, const Image& gt, const std::vector<bool>& keep) {
  std::vector<Rgb> p, g;
  Score s;
  double diff = 0, sum = 0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    const double pl = luminance(pred.pixels[i]), gl = luminance(gt.pixels[i]);
    if (!std::isfinite(pl)) {
      ++s.non_finite;
      continue;
    }
    diff += std::abs(pl - gl), sum += gl;
    p.push_back(pred.pixels[i]);
    g.push_back(gt.pixels[i]);
  }
  const ilf::ErrorMetrics m = ilf::compare(p, g);
  s.rel_l1 = sum > 0 ? diff / sum : 0.0;
  s.mape = m.mape, s.rmse_max = m.rmse_max, s.nrmse = m.nrmse_luma;
  return s;
}

// Whether the point is clear of the geometry: every first hit along 26 directions is the front
// of a surface (or an emitter), no nearer than `clearance`.
bool in_free_space(const RenderScene& scene, const Vec3& at, float clearance) {
  for (int z = -1; z <= 1; ++z)
    for (int y = -1; y <= 1; ++y)
      for (int x = -1; x <= 1; ++x) {
        if (x == 0 && y == 0 && z == 0) continue;
        const Vec3 d = glm::normalize(Vec3(x, y, z));
        const auto hit = scene.intersect(Ray{at, d});
        if (!hit || hit->light >= 0) continue;
        if (hit->t < clearance || glm::dot(hit->ng, d) > 0.0f) return false;
      }
  return true;
}

// Distance from the point to the nearest probe of the grid, in cells (per-axis normalised).
float cells_to_nearest(const Bounds3& region, const Grid& g, const Vec3& at) {
  const Vec3 cell = region.extent() / Vec3(g[0], g[1], g[2]);
  float best = INFINITY;
  for (const Vec3& p : capture::probe_grid(region, g))
    best = std::min(best, glm::length((at - p) / cell));
  return best;
}

struct HeldOut {
  Vec3 at{0.0f};
  float cells = 0;                   // to the nearest probe of the main grid
  Image truth, second, probe;        // at the probe resolution
  Image truth_c, second_c, probe_c;  // at the comparison resolution
  std::vector<bool> emitters;        // comparison pixels that see an emitter of the scene
};

struct Built {
  std::string name;
  ilf::StaticIlf ilf;
  double wall_seconds = 0;  // SLF + build
  double mib = 0;
};

Built build(std::span<const LightProbe> probes, const Scene& room, ilf::Representation r,
            const Settings& s) {
  ilf::BuildOptions options;
  options.representation = r;
  options.face_res = s.face_res;
  options.dir_res = s.dir_res;
  Built b;
  b.name = r == ilf::Representation::Table
               ? "table " + std::to_string(s.face_res) + "/" + std::to_string(s.dir_res)
               : "atlas";
  const auto t0 = std::chrono::steady_clock::now();
  b.ilf = ilf::build_static_ilf(probes, room, options);
  b.wall_seconds = seconds_since(t0);
  const ilf::Ilf& f = b.ilf.ilf;
  const std::size_t bytes =
      r == ilf::Representation::Atlas
          ? b.ilf.build.atlas.bytes
          : f.table.size() * sizeof(Rgb) + f.hits.size() * sizeof(ilf::HitRecord);
  b.mib = static_cast<double>(bytes) / (1024.0 * 1024.0);
  return b;
}

// The fitted light models beside the scene's (stderr).
void print_lights(const std::string& label, const ilf::StaticIlf& b) {
  for (const ilf::FittedLight& f : b.fits) {
    const Light& m = f.model;
    std::fprintf(stderr,
                 "%s model %-8s %-5s at (%.2f, %.2f, %.2f) radius %.3f emission %.4g, %d probes, "
                 "matched '%s' at %.2f m\n",
                 label.c_str(), m.id.c_str(), light_type_name(m.type), m.position.x, m.position.y,
                 m.position.z, m.radius, luminance(m.scaled_emission()),
                 static_cast<int>(f.probes.size()), f.matched_id.c_str(), f.match_distance);
  }
  if (b.fits.empty()) std::fprintf(stderr, "%s: no light model\n", label.c_str());
  for (const ilf::LightBlob& d : b.slf.dropped)
    std::fprintf(stderr, "%s dropped blob of probe %d, %d pixels, dir (%.2f, %.2f, %.2f)\n",
                 label.c_str(), d.probe, d.pixels, d.direction.x, d.direction.y, d.direction.z);
  for (const std::string& msg : b.slf.messages)
    std::fprintf(stderr, "%s slf: %s\n", label.c_str(), msg.c_str());
}

// The atlas's brightest texels (stderr): where a lamp's light may have been fused into a wall.
void print_brightest_texels(const std::string& label, const Scene& room, const ilf::SurfaceAtlas& a,
                            int count) {
  std::vector<std::pair<float, std::uint64_t>> texels;
  for (const ilf::AtlasChart& c : a.charts)
    for (std::uint32_t j = 0; j < c.nv; ++j)
      for (std::uint32_t i = 0; i < c.nu; ++i) {
        const std::uint64_t k = c.first + j * c.nu + i;
        if (c.texel_read(i, j)) texels.emplace_back(luminance(a.radiance[k]), k);
      }
  std::partial_sort(texels.begin(), texels.begin() + std::min<std::size_t>(count, texels.size()),
                    texels.end(), [](const auto& x, const auto& y) { return x.first > y.first; });
  double mean = 0;
  for (const auto& [l, k] : texels)
    mean += l / static_cast<double>(texels.size());
  for (int n = 0; n < count && n < static_cast<int>(texels.size()); ++n) {
    const std::uint64_t k = texels[n].second;
    for (const ilf::AtlasChart& c : a.charts) {
      if (k < c.first || k >= c.first + std::uint64_t{c.nu} * c.nv) continue;
      const auto i = static_cast<std::uint32_t>((k - c.first) % c.nu);
      const auto j = static_cast<std::uint32_t>((k - c.first) / c.nu);
      const Vec3 p = c.texel_point(i, j);
      std::fprintf(stderr,
                   "%s texel %llu on %s at (%.2f, %.2f, %.2f): luminance %.4g (%.0f x the mean "
                   "texel), flags %d, %d views\n",
                   label.c_str(), static_cast<unsigned long long>(k),
                   c.surface >= 0 ? room.surfaces[c.surface].name.c_str() : "?", p.x, p.y, p.z,
                   texels[n].first, texels[n].first / std::max(mean, 1e-30),
                   static_cast<int>(a.flags[k]), static_cast<int>(a.views[k]));
      break;
    }
  }
}

// The pixel of a comparison with the largest luminance error (stderr): its direction, the
// surface it sees and both values.
void print_worst_pixel(const std::string& label, const RenderScene& scene, const ilf::Ilf& f,
                       const Vec3& at, const Image& pred, const Image& gt,
                       const std::vector<bool>& keep) {
  std::size_t worst = keep.size();
  double err = -1, total = 0;
  for (std::size_t i = 0; i < keep.size(); ++i) {
    if (!keep[i]) continue;
    const double e = std::abs(luminance(pred.pixels[i]) - luminance(gt.pixels[i]));
    total += e;
    if (e > err) err = e, worst = i;
  }
  if (worst == keep.size()) return;
  const int x = static_cast<int>(worst) % gt.width, y = static_cast<int>(worst) / gt.width;
  const Vec3 d = latlong_direction(Vec2((x + 0.5f) / gt.width, (y + 0.5f) / gt.height));
  const auto hit = scene.intersect(Ray{at, d});
  std::string seen = "nothing";
  if (hit && hit->surface >= 0) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%s at (%.2f, %.2f, %.2f)",
                  scene.scene().surfaces[hit->surface].name.c_str(), hit->p.x, hit->p.y, hit->p.z);
    seen = buf;
  }
  std::fprintf(stderr,
               "%s worst pixel (%d, %d) dir (%.2f, %.2f, %.2f) sees %s: predicted %.4g, truth "
               "%.4g (%.0f %% of the point's L1 error)\n",
               label.c_str(), x, y, d.x, d.y, d.z, seen.c_str(), luminance(pred.pixels[worst]),
               luminance(gt.pixels[worst]), 100.0 * err / std::max(total, 1e-30));
  // What a lookup along the pixel's centre direction meets.
  for (const Light& l : f.lights) {
    const float t = intersect_emitter(l, Ray{at, d});
    if (std::isfinite(t))
      std::fprintf(stderr, "%s   the centre direction meets light model %s at %.3f m\n",
                   label.c_str(), l.id.c_str(), t);
  }
  if (f.atlas != nullptr) {
    const auto a = f.atlas->trace(at, d);
    if (a) {
      const ilf::AtlasChart& c = f.atlas->charts[a->chart];
      std::fprintf(stderr,
                   "%s   atlas: wall at %.3f m (chart %u on %s), texels %llu %llu %llu %llu "
                   "weights %.2f %.2f %.2f %.2f, read %.4g; lookup %.4g (no lights %.4g)\n",
                   label.c_str(), a->t, a->chart,
                   c.surface >= 0 ? scene.scene().surfaces[c.surface].name.c_str() : "?",
                   static_cast<unsigned long long>(a->texel[0]),
                   static_cast<unsigned long long>(a->texel[1]),
                   static_cast<unsigned long long>(a->texel[2]),
                   static_cast<unsigned long long>(a->texel[3]), a->weight[0], a->weight[1],
                   a->weight[2], a->weight[3], luminance(f.atlas->read(*a)),
                   luminance(f.lookup(at, d, true)), luminance(f.lookup(at, d, false)));
    } else {
      std::fprintf(stderr, "%s   atlas: no wall; lookup %.4g\n", label.c_str(),
                   luminance(f.lookup(at, d, true)));
    }
  } else {
    std::fprintf(stderr, "%s   table lookup %.4g (no lights %.4g)\n", label.c_str(),
                 luminance(f.lookup(at, d, true)), luminance(f.lookup(at, d, false)));
  }
}

// The representation's error at every point (also per point, for the report), averaged over
// the points, on each point's judged pixels; with diagnose, each point's worst pixel and the
// share of its error in pixels that see a light model (`models`).
Score evaluate(const Built& b, const std::vector<HeldOut>& points,
               const std::vector<std::vector<bool>>& keeps,
               const std::vector<std::vector<bool>>& models, const Settings& s,
               const std::string& label, bool per_point, const RenderScene* diagnose) {
  Score total;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const HeldOut& h = points[i];
    const Image slice = slice_at(b.ilf.ilf, h.at, s.compare_width * s.slice_ss,
                                 s.compare_height * s.slice_ss, /*draw_lights=*/false);
    const Image pred = downsample(slice, s.compare_width, s.compare_height);
    const Score one = score(pred, h.truth_c, keeps[i]);
    if (diagnose != nullptr) {
      const std::string where = label + " " + b.name + " point " + std::to_string(i);
      print_worst_pixel(where, *diagnose, b.ilf.ilf, h.at, pred, h.truth_c, keeps[i]);
      double in_models = 0, all = 0;
      std::size_t count = 0;
      for (std::size_t k = 0; k < keeps[i].size(); ++k) {
        if (!keeps[i][k]) continue;
        const double e = std::abs(luminance(pred.pixels[k]) - luminance(h.truth_c.pixels[k]));
        all += e;
        if (models[i][k]) in_models += e, ++count;
      }
      if (count > 0)
        std::fprintf(stderr,
                     "%s: %zu judged pixels see a light model: %.0f %% of the point's L1 error\n",
                     where.c_str(), count, 100.0 * in_models / std::max(all, 1e-30));
    }
    if (per_point)
      std::printf("  %-12s %-12s point %2zu (%6.2f, %5.2f, %6.2f): rel L1 %.4f MAPE %6.2f %%\n",
                  label.c_str(), b.name.c_str(), i, h.at.x, h.at.y, h.at.z, one.rel_l1, one.mape);
    if (one.non_finite > 0 || !(one.rel_l1 < 1.0))
      std::fprintf(stderr,
                   "%s %s: point %zu at (%.3f, %.3f, %.3f): rel L1 %.4g, MAPE %.4g %%, %zu "
                   "non-finite pixels\n",
                   label.c_str(), b.name.c_str(), i, h.at.x, h.at.y, h.at.z, one.rel_l1, one.mape,
                   one.non_finite);
    total += one;
  }
  return total.scaled(1.0 / static_cast<double>(points.size()));
}

class Csv {
 public:
  explicit Csv(const std::string& path) {
    if (path.empty()) return;
    const std::filesystem::path p(path);
    if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path());
    out_.open(path);
    if (!out_) throw std::runtime_error("cannot write " + path);
    out_ << "series,room,grid,probes,method,rel_l1,mape_percent,rmse_over_max,nrmse,build_s,"
            "build_wall_s,mib,floor_rel_l1,floor_mape_percent,floor_rmse_over_max\n";
  }
  void row(const std::string& series, const std::string& room, const Grid& g,
           const std::string& method, const Score& m, const Score& floor, double build_s = NAN,
           double wall_s = NAN, double mib = NAN) {
    if (!out_.is_open()) return;
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%s,%s,%s,%d,%s,%.5f,%.3f,%.5f,%.5f,%.3f,%.3f,%.2f,%.5f,%.3f,%.5f\n",
                  series.c_str(), room.c_str(), grid_name(g).c_str(), g[0] * g[1] * g[2],
                  method.c_str(), m.rel_l1, m.mape, m.rmse_max, m.nrmse, build_s, wall_s, mib,
                  floor.rel_l1, floor.mape, floor.rmse_max);
    out_ << buf;
    out_.flush();
  }

 private:
  std::ofstream out_;
};

void print_header() {
  std::printf("%-12s %-8s %-20s %8s %8s %9s %8s %8s %8s %9s\n", "room", "grid", "method", "rel L1",
              "MAPE %", "RMSE/max", "NRMSE", "build s", "+SLF s", "MiB");
}

void print_row(const std::string& room, const Grid& g, const std::string& method, const Score& m,
               const Built* b = nullptr) {
  std::printf("%-12s %-8s %-20s %8.4f %8.2f %9.5f %8.4f", room.c_str(), grid_name(g).c_str(),
              method.c_str(), m.rel_l1, m.mape, m.rmse_max, m.nrmse);
  if (b != nullptr)
    std::printf(" %8.2f %8.2f %9.2f", b->ilf.build.seconds, b->wall_seconds, b->mib);
  std::printf("\n");
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("Static ILF accuracy at held-out points: 4D table against surface atlas");
  Settings s;
  std::string rooms = "simple-room,uneven-room,studio", grid = "6x2x6", res = "64x32",
              compare = "32x16", sweep_room = "simple-room",
              sweep_grids = "2x1x2,3x1x3,4x2x4,6x2x6,8x3x8", csv_path;
  bool probe_counts = false, per_point = false;
  app.add_option("--rooms", rooms, "Rooms of deploy/scenes, comma-separated")
      ->capture_default_str();
  app.add_option("--grid", grid, "Probe grid NXxNYxNZ over the capture region")
      ->capture_default_str();
  app.add_option("--res", res, "Probe and ground-truth resolution WxH (W = 2H)")
      ->capture_default_str();
  app.add_option("--spp", s.spp, "Probe samples per pixel")->capture_default_str();
  app.add_option("--truth-spp", s.truth_spp, "Ground-truth samples per pixel")
      ->capture_default_str();
  app.add_option("--compare", compare, "Comparison resolution WxH (box filter)")
      ->capture_default_str();
  app.add_option("--slice-ss", s.slice_ss,
                 "ILF slice lookups per comparison pixel side (box-filtered)")
      ->capture_default_str();
  app.add_option("--points", s.points, "Held-out points per room")->capture_default_str();
  app.add_option("--seed", s.seed, "Seed of the held-out points")->capture_default_str();
  app.add_option("--min-spacing", s.min_spacing,
                 "Least distance of a held-out point from every probe, in grid cells")
      ->capture_default_str();
  app.add_option("--lamp-margin", s.lamp_margin,
                 "Comparison pixels left out around those that see an emitter")
      ->capture_default_str();
  app.add_option("--face-res", s.face_res, "Table: cells along the region's longest edge")
      ->capture_default_str();
  app.add_option("--dir-res", s.dir_res, "Table: direction bins per hemisphere side")
      ->capture_default_str();
  app.add_flag("--probe-counts", probe_counts,
               "Also the error against probe count on --sweep-room (grids --sweep-grids)");
  app.add_option("--sweep-room", sweep_room, "Room of the probe-count sweep")
      ->capture_default_str();
  app.add_option("--sweep-grids", sweep_grids, "Grids of the probe-count sweep")
      ->capture_default_str();
  app.add_option("--csv", csv_path, "Write every row as CSV to this file");
  app.add_flag("--per-point", per_point, "Print each point's error");
  bool diagnose = false, mask_models = false;
  app.add_flag("--mask-models", mask_models,
               "Also leave out the pixels that see one of the ILF's light models (SLF's fits), "
               "which slice_at(…, draw_lights = false) still draws for the atlas");
  app.add_flag("--diagnose", diagnose,
               "Print (stderr) the light models, the atlas's brightest texels and each point's "
               "worst pixel");
  CLI11_PARSE(app, argc, argv);

  std::string command;
  for (int i = 0; i < argc; ++i)
    command += (i ? " " : "") + std::string(argv[i]);
  std::printf("%s\n", command.c_str());

  try {
    s.grid = parse_grid(grid);
    if (std::sscanf(res.c_str(), "%dx%d", &s.width, &s.height) != 2 ||
        std::sscanf(compare.c_str(), "%dx%d", &s.compare_width, &s.compare_height) != 2)
      throw std::invalid_argument("bad --res or --compare (want WxH)");
    if (s.points <= 0 || s.slice_ss <= 0) throw std::invalid_argument("--points, --slice-ss > 0");
    std::vector<Grid> sweep;
    if (probe_counts)
      for (const std::string& g : split(sweep_grids))
        sweep.push_back(parse_grid(g));
    std::vector<std::string> room_names = split(rooms);
    const bool sweep_only = probe_counts && std::find(room_names.begin(), room_names.end(),
                                                      sweep_room) == room_names.end();
    if (sweep_only) room_names.push_back(sweep_room);

    std::printf(
        "probes %s at %dx%d, %d spp (seed 1); %d held-out points per room (seed %llu, >= %.2f "
        "cells from every probe); ground truth and noise floor %dx%d at %d spp (seeds 2, 3); "
        "compared at %dx%d luminance (slices %dx%d, box-filtered), pixels that see an emitter "
        "left out (margin %d)%s\n\n",
        grid.c_str(), s.width, s.height, s.spp, s.points, static_cast<unsigned long long>(s.seed),
        s.min_spacing, s.width, s.height, s.truth_spp, s.compare_width, s.compare_height,
        s.compare_width * s.slice_ss, s.compare_height * s.slice_ss, s.lamp_margin,
        mask_models ? ", and those that see a light model" : "");
    Csv csv(csv_path);
    struct SweepRow {
      Grid grid;
      std::string method;
      Score m, floor;
      double build_s, wall_s, mib;
    };
    std::vector<SweepRow> sweep_rows;
    bool header = false;

    for (const std::string& name : room_names) {
      const auto t_room = std::chrono::steady_clock::now();
      const Scene room =
          load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/" + name + "/scene.json");
      const EmbreeDevice device;
      const RenderScene render(device, room);
      const BlackIncidentLight black;
      const PathTracer tracer(render, black);
      const Bounds3& region = room.capture_region;
      const bool in_main = !(sweep_only && name == sweep_room);
      const bool in_sweep = probe_counts && name == sweep_room;

      // Held-out points: far enough from the probes of every grid they are judged with.
      std::vector<Grid> grids;
      if (in_main) grids.push_back(s.grid);
      if (in_sweep) grids.insert(grids.end(), sweep.begin(), sweep.end());
      std::vector<HeldOut> points;
      Rng rng(s.seed, 0x11f0);
      for (int tries = 0; static_cast<int>(points.size()) < s.points; ++tries) {
        if (tries > 100000)
          throw std::runtime_error(name + ": no room for the held-out points; lower --min-spacing");
        const Vec3 at =
            region.lo + Vec3(rng.uniform(), rng.uniform(), rng.uniform()) * region.extent();
        bool ok = in_free_space(render, at, 0.05f);
        for (const Grid& g : grids)
          ok = ok && cells_to_nearest(region, g, at) >= s.min_spacing;
        if (!ok) continue;
        HeldOut h;
        h.at = at;
        h.cells = cells_to_nearest(region, grids.front(), at);
        points.push_back(std::move(h));
      }
      const auto t_truth = std::chrono::steady_clock::now();
      for (std::size_t i = 0; i < points.size(); ++i) {
        HeldOut& h = points[i];
        const std::uint64_t index = 1000 + i;
        h.truth = capture::render_probe(tracer, h.at, {s.width, s.height, s.truth_spp, 2}, index);
        h.second = capture::render_probe(tracer, h.at, {s.width, s.height, s.truth_spp, 3}, index);
        h.probe = capture::render_probe(tracer, h.at, {s.width, s.height, s.spp, 4}, index);
        h.truth_c = downsample(h.truth, s.compare_width, s.compare_height);
        h.second_c = downsample(h.second, s.compare_width, s.compare_height);
        h.probe_c = downsample(h.probe, s.compare_width, s.compare_height);
        h.emitters = emitter_pixels(render, h.at, s.compare_width, s.compare_height);
      }
      const double n = static_cast<double>(points.size());
      float nearest = INFINITY;
      for (const HeldOut& h : points)
        nearest = std::min(nearest, h.cells);
      std::fprintf(stderr, "%s: %zu points (nearest probe %.2f cells), truths in %.1f s\n",
                   name.c_str(), points.size(), nearest, seconds_since(t_truth));
      if (per_point)
        for (std::size_t i = 0; i < points.size(); ++i)
          std::printf("  %-12s point %2zu at (%6.2f, %5.2f, %6.2f), %.2f cells from a probe\n",
                      name.c_str(), i, points[i].at.x, points[i].at.y, points[i].at.z,
                      points[i].cells);

      const auto capture_grid = [&](const Grid& g) {
        const auto t0 = std::chrono::steady_clock::now();
        const auto probes = capture::render_probes(tracer, capture::probe_grid(region, g),
                                                   {s.width, s.height, s.spp, 1});
        std::fprintf(stderr, "%s: %s probes in %.1f s\n", name.c_str(), grid_name(g).c_str(),
                     seconds_since(t0));
        return probes;
      };
      // Both representations built from the probes and judged on the same pixels: those that
      // see no emitter of the scene (and, with --mask-models, none of the light models).
      struct Run {
        std::vector<std::pair<Built, Score>> rows;
        Score floor, probe;  // on the same pixels
        double kept = 0;     // fraction of the pixels judged
      };
      const auto run = [&](const Grid& g, const std::vector<LightProbe>& probes,
                           const std::string& series) {
        Run out;
        std::vector<std::vector<bool>> keeps, models;
        const std::string label = name + " " + grid_name(g);
        for (const auto r : {ilf::Representation::Table, ilf::Representation::Atlas}) {
          Built b = build(probes, room, r, s);
          if (b.ilf.ilf.lights.empty())
            std::fprintf(stderr, "%s %s: SLF found no light\n", label.c_str(), b.name.c_str());
          if (r == ilf::Representation::Atlas) {
            const ilf::AtlasReport& a = b.ilf.build.atlas;
            std::fprintf(stderr,
                         "%s atlas: %zu charts, %zu texels (%zu read, %zu measured, %zu "
                         "lamp-only, %zu filled), texel %.3f/%.3f/%.3f m\n",
                         label.c_str(), a.charts, a.texels, a.read_texels, a.measured, a.lamp_only,
                         a.filled, a.texel_min, a.texel_median, a.texel_max);
          }
          if (diagnose) {
            print_lights(label + " " + b.name, b.ilf);
            if (b.ilf.ilf.atlas != nullptr)
              print_brightest_texels(label, room, *b.ilf.ilf.atlas, 5);
          }
          if (keeps.empty()) {  // the same light models for both (SLF runs on the same probes)
            for (const HeldOut& h : points) {
              std::vector<bool> keep(h.emitters.size(), true);
              leave_out(keep, h.emitters, s.compare_width, s.compare_height, s.lamp_margin);
              models.push_back(
                  model_pixels(b.ilf.ilf, render, h.at, s.compare_width, s.compare_height));
              if (mask_models)
                leave_out(keep, models.back(), s.compare_width, s.compare_height, s.lamp_margin);
              out.kept += static_cast<double>(std::count(keep.begin(), keep.end(), true)) /
                          static_cast<double>(keep.size() * points.size());
              keeps.push_back(std::move(keep));
            }
            for (std::size_t i = 0; i < points.size(); ++i) {
              out.floor += score(points[i].second_c, points[i].truth_c, keeps[i]);
              out.probe += score(points[i].probe_c, points[i].truth_c, keeps[i]);
            }
            out.floor = out.floor.scaled(1.0 / n), out.probe = out.probe.scaled(1.0 / n);
          }
          const Score m =
              evaluate(b, points, keeps, models, s, label, per_point, diagnose ? &render : nullptr);
          csv.row(series, name, g, b.name, m, out.floor, b.ilf.build.seconds, b.wall_seconds,
                  b.mib);
          out.rows.emplace_back(std::move(b), m);
        }
        return out;
      };

      Run main_run;  // of the main grid
      if (in_main) {
        main_run = run(s.grid, capture_grid(s.grid), "rooms");
        if (!header) print_header(), header = true;
        for (const auto& [b, m] : main_run.rows)
          print_row(name, s.grid, b.name, m, &b);
        print_row(name, s.grid, "probe at the point", main_run.probe);
        print_row(name, s.grid, "noise floor", main_run.floor);
        std::printf("%-12s %zu points, nearest probe %.2f cells, %.1f %% of the pixels judged\n",
                    name.c_str(), points.size(), nearest, 100.0 * main_run.kept);
        csv.row("rooms", name, s.grid, "probe at the point", main_run.probe, main_run.floor);
        csv.row("rooms", name, s.grid, "noise floor", main_run.floor, main_run.floor);
      }
      if (in_sweep) {
        for (const Grid& g : sweep) {
          // The main grid's ILFs serve again (their CSV rows are also the "rooms" ones).
          const bool reuse = in_main && g == s.grid && !main_run.rows.empty();
          const Run r = reuse ? std::move(main_run) : run(g, capture_grid(g), "probe-counts");
          for (const auto& [b, m] : r.rows) {
            if (reuse)
              csv.row("probe-counts", name, g, b.name, m, r.floor, b.ilf.build.seconds,
                      b.wall_seconds, b.mib);
            sweep_rows.push_back(
                {g, b.name, m, r.floor, b.ilf.build.seconds, b.wall_seconds, b.mib});
          }
        }
      }
      std::fprintf(stderr, "%s: done in %.1f s\n", name.c_str(), seconds_since(t_room));
    }

    if (probe_counts) {
      std::printf("\nerror against probe count, %s (the same %d held-out points)\n",
                  sweep_room.c_str(), s.points);
      std::printf("%-8s %6s %-14s %8s %8s %9s %8s %8s %9s %12s %12s\n", "grid", "probes", "method",
                  "rel L1", "MAPE %", "RMSE/max", "NRMSE", "build s", "MiB", "floor rel L1",
                  "floor MAPE %");
      for (const SweepRow& r : sweep_rows)
        std::printf("%-8s %6d %-14s %8.4f %8.2f %9.5f %8.4f %8.2f %9.2f %12.4f %12.2f\n",
                    grid_name(r.grid).c_str(), r.grid[0] * r.grid[1] * r.grid[2], r.method.c_str(),
                    r.m.rel_l1, r.m.mape, r.m.rmse_max, r.m.nrmse, r.build_s, r.mib, r.floor.rel_l1,
                    r.floor.mape);
    }
    if (!csv_path.empty()) std::fprintf(stderr, "csv -> %s\n", csv_path.c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_ilf_accuracy: %s\n", e.what());
    return 1;
  }
  return 0;
}
