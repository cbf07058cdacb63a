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
// 1024, noise floor 0.045): --spp 1024 for the atlas's own error, at ~4x the probes' time
// (with --truth-spp 8192 too: simple-room 0.042, uneven-room 0.042, floors 0.022, a probe at
// the point 0.048). Rooms with glossy surfaces (glossy-room) add a row "atlas, no lobes": the
// same probes fused as if every surface were Lambertian (0.168 against 0.081 with the lobes).
// Default run: about 8 min on 2 cores (three rooms); --probe-counts on simple-room: ~4 min.
//
// --dcp (off by default): for each room, DCP (default DcpOptions) from each representation,
// captured under the scene's declared state, then the main light ("spot") dimmed to 40 % and
// moved (simple-room, uneven-room: to (1.8, 5.5, -1.4) aiming down; studio: to (2.2, 2.8, 1.6)
// aiming at the table's centre; the move also puts the intensity back at 100 %). The truth of
// each state: the held-out points path-traced in the scene with that state applied, at
// --truth-spp with seeds 2 and 3 (the floor). Each snapshot is read at the points through
// Snapshot::lookup(…, include_lights = false), with the same supersampling, box filter and
// masks (the emitters of the changed scene) as the static comparison, beside the static ILF
// read the same way (Ilf::lookup, include_lights = false) at the same points under the
// declared state ("L1/stat", "MAPE/st": the change's error over that one), the snapshot before
// any change, the static ILF left unchanged against the changed truth ("no DCP": what the change
// does at the points), DCP's precompute seconds and each change's ms. In a room with one light a
// dim is an exact rescale on both sides: its relative errors are the static ones. With
// --diagnose, also where the unchanged snapshot departs from the static ILF (stderr): it
// replaces the estimated samples (table entries filled over a lamp, atlas texels filled or
// lamp-only) by DCP's model even at the captured state.
//   build/release/tests/bench/bench_ilf_accuracy --points 5 --dcp   (~6 min on 2 idle cores)
// --frames (off by default): for each room with deploy/scenes/<room>/objects.json, the objects
// seen from --frame-camera ("main", of the objects file or else the scene) at --frame-res, lit
// by each representation as `tilf render ilf` renders them (IlfObjectRenderer, differential
// catcher, seed 3), against `tilf render ref`'s path trace of the room with the objects in it
// (seed 1; seed 2: the noise floor), all at --frame-spp. Relative L1 (and MAPE) of luminance
// over the whole frame, the background (pixels none of whose 4x4 primary rays meets an object),
// split into what the capture region sees (ObjectRenderer::room_view's lookup along the ray or
// from the region towards the room point: "room", and "catch" for the catcher) and what is
// hidden from it (room_view then reads whatever lies between the region and the point), and
// the object pixels; then the same on --frame-bin blocks (box-filtered). At 1024 spp the
// floor of simple-room stays high (frame 0.22): the mirror ball and the glossy torus reflect
// the small spot onto the room, caustics the path tracer finds only as fireflies, which also
// binning hardly lowers. --frames-only skips the held-out points (probes and both builds only);
// --frames-out DIR writes every frame (EXR, PNG), its ratio to the first reference (PNG: red
// brighter, blue darker, saturating at 2×) and a pixel-class map (white: objects; grey:
// seen; red: hidden).
//   build/release/tests/bench/bench_ilf_accuracy --rooms simple-room,studio --frames-only
//     --frame-spp 1024   (~5 min on 2 idle cores)
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/latlong.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/objects.hpp>
#include <tilf/render/progress.hpp>
#include <tilf/render/renderer.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

#include <tbb/parallel_for.h>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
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
            const Settings& s, bool glossy_lobes = true) {
  ilf::BuildOptions options;
  options.representation = r;
  options.atlas.glossy_lobes = glossy_lobes;
  options.face_res = s.face_res;
  options.dir_res = s.dir_res;
  Built b;
  b.name = r == ilf::Representation::Table
               ? "table " + std::to_string(s.face_res) + "/" + std::to_string(s.dir_res)
           : glossy_lobes ? "atlas"
                          : "atlas, no lobes";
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
    const Image pred = box_downsample(slice, s.compare_width, s.compare_height);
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

// ---- --dcp: light changes propagated by DCP against new path traces at the held-out points.

// A light state for the room's main light (by the scene's id).
struct Change {
  std::string name;
  LightChange change;
};

// The held-out changes of the room's main light: a move (with its intensity back at 100 %) and
// a dim to 40 %. Applied in the order given (dim first: a pure rescale, then the move).
std::vector<Change> held_out_changes(const std::string& room_name, const Scene& room) {
  std::vector<Change> out;
  const Light* main_light = nullptr;
  for (const Light& l : room.lights)
    if (l.id == "spot") main_light = &l;
  if (main_light == nullptr && !room.lights.empty()) main_light = &room.lights.front();
  if (main_light == nullptr) return out;
  LightChange dim;
  dim.id = main_light->id;
  dim.intensity = 0.4f;
  out.push_back({"dim 40%", dim});
  LightChange move;
  move.id = main_light->id;
  move.intensity = 1.0f;
  if (room_name == "simple-room" || room_name == "uneven-room") {
    move.position = Vec3(1.8f, 5.5f, -1.4f);
    move.direction = Vec3(0.0f, -1.0f, 0.0f);
  } else if (room_name == "studio") {
    // From the back right corner of the ceiling, aimed at the table's centre (was (0, 2.8, 2)).
    move.position = Vec3(2.2f, 2.8f, 1.6f);
    move.direction = glm::normalize(Vec3(0.0f, 0.75f, 0.0f) - *move.position);
  } else {
    move.position = main_light->position + Vec3(1.8f, 0.0f, -1.4f);
    move.direction = main_light->direction;
  }
  out.push_back({"move", move});
  return out;
}

std::string describe(const LightChange& c) {
  char buf[256];
  std::string s = "'" + c.id + "'";
  if (c.position) {
    std::snprintf(buf, sizeof buf, " to (%.2f, %.2f, %.2f)", c.position->x, c.position->y,
                  c.position->z);
    s += buf;
  }
  if (c.direction) {
    std::snprintf(buf, sizeof buf, " aiming (%.2f, %.2f, %.2f)", c.direction->x, c.direction->y,
                  c.direction->z);
    s += buf;
  }
  if (c.intensity) {
    std::snprintf(buf, sizeof buf, " at %.0f %%", 100.0 * *c.intensity);
    s += buf;
  }
  return s;
}

// Lat-long image of any lookup(at, dir) at w x h (pixel centres).
template <class Lookup>
Image lookup_slice(const Lookup& lookup, const Vec3& at, int w, int h) {
  Image img(w, h);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x)
      img.at(x, y) = lookup(at, latlong_direction(Vec2((x + 0.5f) / w, (y + 0.5f) / h)));
  });
  return img;
}

// Ground truth at the held-out points under one light state.
struct StateTruth {
  std::vector<Image> truth, second;  // at the comparison resolution
  std::vector<std::vector<bool>> keep;
  Score floor;
};

StateTruth state_truth(const Scene& lit, const std::vector<HeldOut>& points, const Settings& s,
                       std::span<const Light> model_lights, bool mask_models) {
  const EmbreeDevice device;
  const RenderScene render(device, lit);
  const BlackIncidentLight black;
  const PathTracer tracer(render, black);
  StateTruth out;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const std::uint64_t index = 1000 + i;
    const Vec3& at = points[i].at;
    out.truth.push_back(box_downsample(
        capture::render_probe(tracer, at, {s.width, s.height, s.truth_spp, 2}, index),
        s.compare_width, s.compare_height));
    out.second.push_back(box_downsample(
        capture::render_probe(tracer, at, {s.width, s.height, s.truth_spp, 3}, index),
        s.compare_width, s.compare_height));
    std::vector<bool> keep(static_cast<std::size_t>(s.compare_width) * s.compare_height, true);
    leave_out(keep, emitter_pixels(render, at, s.compare_width, s.compare_height), s.compare_width,
              s.compare_height, s.lamp_margin);
    if (mask_models)
      leave_out(keep, light_pixels(model_lights, render, at, s.compare_width, s.compare_height),
                s.compare_width, s.compare_height, s.lamp_margin);
    out.floor += score(out.second.back(), out.truth.back(), keep);
    out.keep.push_back(std::move(keep));
  }
  out.floor = out.floor.scaled(1.0 / static_cast<double>(points.size()));
  return out;
}

// A lookup's error at every point against a truth, averaged; points with non-finite pixels
// or rel L1 >= 1 are named on stderr.
template <class Lookup>
Score score_lookup(const Lookup& lookup, const std::vector<HeldOut>& points, const StateTruth& t,
                   const Settings& s, const std::string& label, bool per_point) {
  Score total;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const Image pred =
        box_downsample(lookup_slice(lookup, points[i].at, s.compare_width * s.slice_ss,
                                    s.compare_height * s.slice_ss),
                       s.compare_width, s.compare_height);
    const Score one = score(pred, t.truth[i], t.keep[i]);
    if (per_point)
      std::printf("  %-30s point %2zu: rel L1 %.4f MAPE %6.2f %%\n", label.c_str(), i, one.rel_l1,
                  one.mape);
    if (one.non_finite > 0 || !(one.rel_l1 < 1.0))
      std::fprintf(stderr, "%s: point %zu: rel L1 %.4g, MAPE %.4g %%, %zu non-finite pixels\n",
                   label.c_str(), i, one.rel_l1, one.mape, one.non_finite);
    total += one;
  }
  return total.scaled(1.0 / static_cast<double>(points.size()));
}

void print_dcp_header() {
  std::printf("%-12s %-8s %-18s %8s %8s %9s %8s %8s %8s %10s %9s %12s %12s\n", "room", "change",
              "method", "rel L1", "MAPE %", "RMSE/max", "NRMSE", "L1/stat", "MAPE/st", "precomp s",
              "change ms", "floor rel L1", "floor MAPE %");
}

void print_dcp_row(const std::string& room, const std::string& change, const std::string& method,
                   const Score& m, const Score& floor, const Score* statics, double precompute_s,
                   double change_ms) {
  std::printf("%-12s %-8s %-18s %8.4f %8.2f %9.5f %8.4f", room.c_str(), change.c_str(),
              method.c_str(), m.rel_l1, m.mape, m.rmse_max, m.nrmse);
  if (statics != nullptr)
    std::printf(" %8.2f %8.2f", m.rel_l1 / statics->rel_l1, m.mape / statics->mape);
  else
    std::printf(" %8s %8s", "-", "-");
  if (std::isfinite(precompute_s))
    std::printf(" %10.2f", precompute_s);
  else
    std::printf(" %10s", "-");
  if (std::isfinite(change_ms))
    std::printf(" %9.1f", change_ms);
  else
    std::printf(" %9s", "-");
  std::printf(" %12.4f %12.2f\n", floor.rel_l1, floor.mape);
  std::fflush(stdout);
}

// For each representation: DCP from the static ILF (captured under the scene's declared state),
// the held-out changes applied in turn, each snapshot's slices against new path traces at the
// same points; beside the static ILF at the same points and the same lookup
// (include_lights = false) against the declared state's truth.
void run_dcp(const std::string& name, const Scene& room, const std::vector<HeldOut>& points,
             const std::vector<const Built*>& builds, const Settings& s, bool mask_models,
             bool per_point, bool diagnose) {
  const std::vector<Change> changes = held_out_changes(name, room);
  if (changes.empty() || builds.empty()) {
    std::printf("%-12s DCP: no light to change\n", name.c_str());
    return;
  }
  const auto t_truth = std::chrono::steady_clock::now();
  // The models as SLF fitted them (the same for both representations), for --mask-models.
  std::vector<Light> models;
  for (const Light& l : builds.front()->ilf.ilf.lights)
    if (l.on) models.push_back(l);
  Scene model_scene;
  model_scene.lights = models;

  // The declared state's truths are the static comparison's (seeds 2, 3, the scene's emitters).
  StateTruth captured;
  {
    const EmbreeDevice device;
    const RenderScene render(device, room);
    for (const HeldOut& h : points) {
      captured.truth.push_back(h.truth_c);
      captured.second.push_back(h.second_c);
      std::vector<bool> keep(h.emitters.size(), true);
      leave_out(keep, h.emitters, s.compare_width, s.compare_height, s.lamp_margin);
      if (mask_models)
        leave_out(keep, light_pixels(models, render, h.at, s.compare_width, s.compare_height),
                  s.compare_width, s.compare_height, s.lamp_margin);
      captured.floor += score(captured.second.back(), captured.truth.back(), keep);
      captured.keep.push_back(std::move(keep));
    }
    captured.floor = captured.floor.scaled(1.0 / static_cast<double>(points.size()));
  }
  std::vector<StateTruth> truths;
  Scene lit = room;
  for (const Change& c : changes) {
    const LightState state{{c.change}};
    apply_light_state(lit, state);
    // The models under the same change (ids are the scene's where SLF matched them).
    std::vector<Light> moved_models;
    if (mask_models) {
      Scene m = model_scene;
      LightState ms;
      for (const Light& l : m.lights)
        if (l.id == c.change.id) ms.lights.push_back(c.change);
      apply_light_state(m, ms);
      moved_models = m.lights;
    }
    truths.push_back(state_truth(lit, points, s, moved_models, mask_models));
  }
  std::fprintf(stderr, "%s: DCP truths (%zu states) in %.1f s\n", name.c_str(), changes.size(),
               seconds_since(t_truth));
  for (const Change& c : changes)
    std::printf("%-12s %s: %s\n", name.c_str(), c.name.c_str(), describe(c.change).c_str());
  print_dcp_header();

  std::vector<std::string> failures;
  for (const Built* b : builds) {
    const std::string label = name + " " + b->name;
    const auto f = std::make_shared<const ilf::Ilf>(b->ilf.ilf);
    const Score statics =
        score_lookup([&](const Vec3& at, const Vec3& d) { return f->lookup(at, d, false); }, points,
                     captured, s, label + " static", per_point);
    print_dcp_row(name, "none", b->name + " static", statics, captured.floor, nullptr, NAN, NAN);
    try {
      const auto t0 = std::chrono::steady_clock::now();
      ilf::Dcp dcp(f, room, current_light_state(room), ilf::DcpOptions{});
      const double wall = seconds_since(t0);
      const ilf::DcpPrecomputeReport& rep = dcp.precompute_report();
      std::fprintf(
          stderr,
          "%s DCP: precomputed in %.2f s (wall %.2f s): %zu UPoints (%zu observed, %zu "
          "borrowed), %zu linked entries, %zu viewed (%d per side), %zu at their own point, "
          "%d bounces\n",
          label.c_str(), rep.seconds, wall, rep.upoints, rep.observed, rep.borrowed,
          rep.linked_entries, rep.viewed_entries, rep.view_subsamples, rep.own_view_entries,
          rep.bounces);
      for (std::size_t k = 0; k < rep.emission_scale.size() && k < dcp.lights().size(); ++k)
        std::fprintf(stderr, "%s DCP: light %s emission scale %.3f\n", label.c_str(),
                     dcp.lights()[k].id.c_str(), rep.emission_scale[k]);
      {
        const ilf::Snapshot snap = dcp.snapshot();
        const Score m =
            score_lookup([&](const Vec3& at, const Vec3& d) { return snap.lookup(at, d, false); },
                         points, captured, s, label + " dcp unchanged", per_point);
        print_dcp_row(name, "none", b->name + " DCP", m, captured.floor, &statics, rep.seconds,
                      NAN);
        if (diagnose)  // where the unchanged snapshot departs from the static ILF most
          for (std::size_t i = 0; i < points.size(); ++i) {
            const int w = s.compare_width * s.slice_ss, h = s.compare_height * s.slice_ss;
            const Image a =
                lookup_slice([&](const Vec3& at, const Vec3& d) { return f->lookup(at, d, false); },
                             points[i].at, w, h);
            const Image c = lookup_slice(
                [&](const Vec3& at, const Vec3& d) { return snap.lookup(at, d, false); },
                points[i].at, w, h);
            double sum = 0, total = 0, worst = -1;
            std::size_t k_worst = 0, moved = 0;
            for (std::size_t k = 0; k < a.pixels.size(); ++k) {
              const double e = std::abs(luminance(c.pixels[k]) - luminance(a.pixels[k]));
              sum += e, total += luminance(a.pixels[k]);
              moved += e > 1e-3 * luminance(a.pixels[k]);
              if (e > worst) worst = e, k_worst = k;
            }
            const int x = static_cast<int>(k_worst) % w, y = static_cast<int>(k_worst) / w;
            const Vec3 d = latlong_direction(Vec2((x + 0.5f) / w, (y + 0.5f) / h));
            const EmbreeDevice device;
            const RenderScene render(device, room);
            const auto hit = render.intersect(Ray{points[i].at, d});
            std::fprintf(
                stderr,
                "%s unchanged snapshot point %zu: rel L1 to the static ILF %.4f (all "
                "pixels), %zu of %zu lookups differ by > 0.1 %%; largest at dir (%.2f, "
                "%.2f, %.2f) seeing %s: static %.4g, snapshot %.4g\n",
                label.c_str(), i, sum / std::max(total, 1e-30), moved, a.pixels.size(), d.x, d.y,
                d.z,
                hit ? (hit->light >= 0 ? "a light" : room.surfaces[hit->surface].name.c_str())
                    : "nothing",
                luminance(a.pixels[k_worst]), luminance(c.pixels[k_worst]));
          }
      }
      for (std::size_t c = 0; c < changes.size(); ++c) {
        const LightChange& ch = changes[c].change;
        const bool known = std::any_of(dcp.lights().begin(), dcp.lights().end(),
                                       [&](const Light& l) { return l.id == ch.id; });
        if (!known) {
          failures.push_back(label + ": no light model '" + ch.id + "' to change");
          continue;
        }
        const ilf::DcpResult r = dcp.apply(LightState{{ch}});
        for (const std::string& w : r.warnings)
          std::fprintf(stderr, "%s DCP %s: warning: %s\n", label.c_str(), changes[c].name.c_str(),
                       w.c_str());
        std::fprintf(stderr,
                     "%s DCP %s: %.1f ms, %zu moved, %zu rescaled, %llu rays, %zu UPoints "
                     "updated, %zu skipped\n",
                     label.c_str(), changes[c].name.c_str(), r.seconds * 1e3, r.lights_moved,
                     r.lights_rescaled, static_cast<unsigned long long>(r.rays), r.upoints_updated,
                     r.upoints_skipped);
        const ilf::Snapshot snap = dcp.snapshot();
        const Score m =
            score_lookup([&](const Vec3& at, const Vec3& d) { return snap.lookup(at, d, false); },
                         points, truths[c], s, label + " dcp " + changes[c].name, per_point);
        print_dcp_row(name, changes[c].name, b->name + " DCP", m, truths[c].floor, &statics,
                      rep.seconds, r.seconds * 1e3);
        // What the change does to the points: the static ILF left as captured.
        const Score stale =
            score_lookup([&](const Vec3& at, const Vec3& d) { return f->lookup(at, d, false); },
                         points, truths[c], s, label + " no DCP " + changes[c].name, false);
        print_dcp_row(name, changes[c].name, b->name + " no DCP", stale, truths[c].floor, &statics,
                      NAN, NAN);
      }
    } catch (const std::exception& e) {
      failures.push_back(label + ": DCP failed: " + e.what());
    }
  }
  for (const std::string& f : failures)
    std::printf("%s\n", f.c_str());
  std::printf("%-12s %zu points; floors: none %.4f / %.2f %%", name.c_str(), points.size(),
              captured.floor.rel_l1, captured.floor.mape);
  for (std::size_t c = 0; c < changes.size(); ++c)
    std::printf(", %s %.4f / %.2f %%", changes[c].name.c_str(), truths[c].floor.rel_l1,
                truths[c].floor.mape);
  std::printf(" (rel L1 / MAPE)\n");
}

// ---- --frames: ILF-lit frames of the room's objects against reference path traces.

struct FrameSettings {
  int width = 320, height = 180, spp = 1024;
  int bin = 4;  // the binned comparison: bin x bin pixel blocks, box-filtered
  std::string camera = "main", out_dir;
};

// What a background pixel's room point is to the capture, as ObjectRenderer::room_view reads
// it: Through, the camera ray crosses the region before the room (the lookup is along the ray
// itself); Seen, the point is in sight of the region's centre or of the region's point nearest
// to it (the lookup is from there); Hidden, in sight of neither (the lookup from the nearest
// point then reads whatever lies in between: the capture never saw the point from there).
enum class Sight { Through, Seen, Hidden };

bool crosses_box(const Ray& ray, const Bounds3& box, float t_end) {
  float t0 = 0.0f, t1 = t_end;
  for (int a = 0; a < 3; ++a) {
    const float inv = 1.0f / ray.dir[a];
    float ta = (box.lo[a] - ray.origin[a]) * inv, tb = (box.hi[a] - ray.origin[a]) * inv;
    if (ta > tb) std::swap(ta, tb);
    t0 = std::max(t0, ta), t1 = std::min(t1, tb);
    if (!(t0 <= t1)) return false;
  }
  return true;
}

Sight sight(const RenderScene& room, const Bounds3& region, const Ray& ray) {
  const auto hit = room.intersect(ray);
  if (crosses_box(ray, region, hit ? hit->t : INFINITY)) return Sight::Through;
  if (!hit) return Sight::Seen;
  const Vec3 centre = 0.5f * (region.lo + region.hi);
  if (!room.occluded(centre, hit->p)) return Sight::Seen;
  return room.occluded(glm::clamp(hit->p, region.lo, region.hi), hit->p) ? Sight::Hidden
                                                                         : Sight::Seen;
}

// Sums bin x bin blocks (width and height must divide); a block is in a mask if all its pixels
// are (all_of) or if any is.
std::vector<bool> bin_mask(const std::vector<bool>& m, int w, int h, int bin, bool all_of) {
  std::vector<bool> out(static_cast<std::size_t>(w / bin) * (h / bin), all_of);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const std::size_t o = static_cast<std::size_t>(y / bin) * (w / bin) + x / bin;
      const bool v = m[static_cast<std::size_t>(y) * w + x];
      out[o] = all_of ? out[o] && v : out[o] || v;
    }
  return out;
}

// The hidden pixels' error split by what their wall point's texel holds: fused from k probe
// views (k > 0), or none (DCP's model alone, at the texel's own point).
void print_hidden_by_views(const std::string& name, const ilf::SurfaceAtlas& atlas,
                           const Camera& camera, float aspect, const FrameSettings& fs,
                           const std::vector<bool>& hidden, const Image& frame, const Image& ref) {
  std::map<int, std::array<double, 3>> by_views;  // Σ|frame − ref|, Σ ref, pixels
  for (int y = 0; y < fs.height; ++y) {
    for (int x = 0; x < fs.width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * fs.width + x;
      if (!hidden[i]) continue;
      const Ray centre =
          camera.generate(Vec2((x + 0.5f) / fs.width, (y + 0.5f) / fs.height), aspect);
      const auto hit = atlas.trace(centre.origin, centre.dir);
      if (!hit) continue;
      const auto nearest = std::max_element(hit->weight.begin(), hit->weight.end());
      const std::uint64_t t = hit->texel[static_cast<std::size_t>(nearest - hit->weight.begin())];
      auto& [diff, sum, pixels] =
          by_views[(atlas.flags[t] & ilf::kTexelMeasured) ? atlas.views[t] : 0];
      diff += std::abs(luminance(frame.pixels[i]) - luminance(ref.pixels[i]));
      sum += luminance(ref.pixels[i]);
      pixels += 1;
    }
  }
  for (const auto& [views, c] : by_views)
    std::printf("%-12s hidden pixels whose texel has %d probe views: %.0f, relative L1 %.4f\n",
                name.c_str(), views, c[2], c[0] / c[1]);
}

void run_frames(const std::string& name, const Scene& room, const std::vector<const Built*>& builds,
                const FrameSettings& fs) {
  const std::filesystem::path objects_path =
      std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes" / name / "objects.json";
  if (!std::filesystem::exists(objects_path)) {
    std::printf("%-12s frames: no objects.json, skipped\n", name.c_str());
    return;
  }
  const ObjectSet objects = load_objects(objects_path);
  Camera camera;
  if (const auto it = objects.scene.cameras.find(fs.camera); it != objects.scene.cameras.end())
    camera = it->second;
  else if (const auto jt = room.cameras.find(fs.camera); jt != room.cameras.end())
    camera = jt->second;
  else
    throw std::invalid_argument(name + ": no camera '" + fs.camera + "'");

  const EmbreeDevice device;
  RenderSettings rs;
  rs.width = fs.width, rs.height = fs.height;
  const auto render_timed = [&](const RadianceEstimator& est, std::uint64_t seed,
                                const std::string& what) {
    rs.seed = seed;
    const auto t0 = std::chrono::steady_clock::now();
    Image img = render_image(est, camera, rs, fs.spp);
    std::fprintf(stderr, "%s frames: %s in %.1f s\n", name.c_str(), what.c_str(),
                 seconds_since(t0));
    return img;
  };
  // References: the room with the objects in it, path-traced (as `tilf render ref`).
  const RenderScene with(device, with_objects(room, objects));
  const BlackIncidentLight black;
  PathTracerOptions pt;
  pt.max_depth = 16;
  const PathTracer tracer(with, black, pt);
  const Image ref_a = render_timed(tracer, 1, "reference seed 1");
  const Image ref_b = render_timed(tracer, 2, "reference seed 2");

  // ILF-lit (as `tilf render ilf`, differential catcher), seed 3.
  ObjectRenderOptions options;
  options.paths.max_depth = 16;
  options.differential = true;
  std::vector<std::pair<std::string, Image>> lit_frames;
  const std::size_t n = static_cast<std::size_t>(fs.width) * fs.height;
  std::vector<bool> object_px;   // any of 4x4 primary rays across the pixel meets an object
  std::vector<Sight> sights(n);  // of the pixel centre's room point
  std::vector<ViewKind> centre_kind(n);
  std::array<std::size_t, 5> kinds{};  // by the pixel centre's ViewKind
  const RenderScene bare(device, room);
  const float aspect = static_cast<float>(fs.width) / static_cast<float>(fs.height);
  for (const Built* b : builds) {
    const ilf::IlfObjectRenderer lit(device, room, objects,
                                     std::make_shared<const ilf::Ilf>(b->ilf.ilf), options);
    if (object_px.empty()) {
      object_px.assign(n, false);
      for (int y = 0; y < fs.height; ++y)
        for (int x = 0; x < fs.width; ++x) {
          const std::size_t i = static_cast<std::size_t>(y) * fs.width + x;
          for (int k = 0; k < 16 && !object_px[i]; ++k) {
            const Vec2 film((x + (k % 4 + 0.5f) / 4.0f) / fs.width,
                            (y + (k / 4 + 0.5f) / 4.0f) / fs.height);
            object_px[i] = lit.renderer().view(camera.generate(film, aspect)) == ViewKind::Object;
          }
          const Ray centre =
              camera.generate(Vec2((x + 0.5f) / fs.width, (y + 0.5f) / fs.height), aspect);
          centre_kind[i] = lit.renderer().view(centre);
          ++kinds[static_cast<std::size_t>(centre_kind[i])];
          sights[i] = sight(bare, lit.renderer().region(), centre);
        }
    }
    lit_frames.emplace_back(b->name, render_timed(lit.renderer(), 3, "ILF-lit " + b->name));
    // As the service renders it: through DCP's snapshot at the captured state, whose model
    // stands in for the samples the probes did not measure (holes, lamp-only texels).
    const auto capture = std::make_shared<const ilf::Ilf>(b->ilf.ilf);
    const ilf::Dcp dcp(capture, room, ilf::capture_light_state(*capture, room), ilf::DcpOptions{});
    const ilf::IlfObjectRenderer served(device, room, objects, dcp.snapshot(), options);
    lit_frames.emplace_back(b->name + " DCP",
                            render_timed(served.renderer(), 3, "ILF-lit " + b->name + " DCP"));
  }
  // Background pixels: seen by the capture (the room, the catcher: by the pixel centre) or
  // hidden from it.
  std::vector<bool> all(n, true), background(n), seen(n), seen_room(n), seen_catcher(n), hidden(n);
  for (std::size_t i = 0; i < n; ++i) {
    background[i] = !object_px[i];
    seen[i] = background[i] && sights[i] != Sight::Hidden;
    seen_room[i] = seen[i] && centre_kind[i] != ViewKind::Catcher;
    seen_catcher[i] = seen[i] && centre_kind[i] == ViewKind::Catcher;
    hidden[i] = background[i] && sights[i] == Sight::Hidden;
  }
  const auto count = [](const std::vector<bool>& m) {
    return static_cast<std::size_t>(std::count(m.begin(), m.end(), true));
  };
  for (const Built* b : builds) {
    for (const auto& [method, frame] : lit_frames)
      if (b->ilf.ilf.atlas != nullptr && method == b->name + " DCP")
        print_hidden_by_views(name, *b->ilf.ilf.atlas, camera, aspect, fs, hidden, frame, ref_a);
  }
  std::size_t through = 0;
  for (std::size_t i = 0; i < n; ++i)
    through += background[i] && sights[i] == Sight::Through;
  std::printf(
      "%-12s frames: camera '%s' %dx%d, %d spp (references seeds 1, 2; ILF-lit seed 3; max "
      "depth 16; differential catcher)\n%-12s pixels: %zu background (no object under any of "
      "4x4 rays: %zu seen by the capture, %zu of them through the region; %zu hidden from it), "
      "%zu on objects; pixel centres see: room %zu, catcher %zu, light %zu, object %zu, "
      "nothing %zu\n",
      name.c_str(), fs.camera.c_str(), fs.width, fs.height, fs.spp, name.c_str(), count(background),
      count(seen), through, count(hidden), n - count(background),
      kinds[static_cast<int>(ViewKind::Room)], kinds[static_cast<int>(ViewKind::Catcher)],
      kinds[static_cast<int>(ViewKind::Light)], kinds[static_cast<int>(ViewKind::Object)],
      kinds[static_cast<int>(ViewKind::Nothing)]);

  // Rows at full resolution and binned (the bins in a mask: all their pixels background, seen
  // or hidden; for the objects, any pixel on an object).
  const int bw = fs.width / fs.bin, bh = fs.height / fs.bin;
  const bool binned = fs.bin > 1 && fs.width % fs.bin == 0 && fs.height % fs.bin == 0;
  for (int pass = 0; pass < (binned ? 2 : 1); ++pass) {
    const bool b = pass == 1;
    const auto img = [&](const Image& i) { return b ? box_downsample(i, bw, bh) : i; };
    const auto mask = [&](const std::vector<bool>& m, bool all_of) {
      return b ? bin_mask(m, fs.width, fs.height, fs.bin, all_of) : m;
    };
    const std::vector<bool> m_all = mask(all, true), m_bg = mask(background, true),
                            m_room = mask(seen_room, true), m_catcher = mask(seen_catcher, true),
                            m_hidden = mask(hidden, true), m_obj = mask(object_px, false);
    const Image ra = img(ref_a);
    if (b)
      std::printf(
          "%-12s binned %dx%d (%dx%d box): %zu background bins (seen: %zu room, %zu "
          "catcher; %zu hidden), %zu with an object pixel\n",
          name.c_str(), bw, bh, fs.bin, fs.bin, count(m_bg), count(m_room), count(m_catcher),
          count(m_hidden), count(m_obj));
    std::printf("%-12s %-7s %-22s %8s %8s %8s %8s %8s %8s %9s %8s\n", "room", "res",
                "frame against ref 1", "frame L1", "MAPE %", "bg L1", "MAPE %", "room L1",
                "catch L1", "hidden L1", "obj L1");
    const auto row = [&](const std::string& what, const Image& full) {
      const Image p = img(full);
      const Score w = score(p, ra, m_all), bg = score(p, ra, m_bg), ro = score(p, ra, m_room),
                  ca = score(p, ra, m_catcher), hi = score(p, ra, m_hidden),
                  ob = score(p, ra, m_obj);
      char res[32];
      std::snprintf(res, sizeof res, "%dx%d", p.width, p.height);
      std::printf("%-12s %-7s %-22s %8.4f %8.2f %8.4f %8.2f %8.4f %8.4f %9.4f %8.4f\n",
                  name.c_str(), res, what.c_str(), w.rel_l1, w.mape, bg.rel_l1, bg.mape, ro.rel_l1,
                  ca.rel_l1, hi.rel_l1, ob.rel_l1);
      if (w.non_finite > 0)
        std::printf("%-12s %s: %zu non-finite pixels\n", name.c_str(), what.c_str(), w.non_finite);
    };
    for (const auto& [method, frame] : lit_frames)
      row("ILF-lit " + method, frame);
    row("noise floor (ref 2)", ref_b);
  }
  std::fflush(stdout);

  if (!fs.out_dir.empty()) {
    const std::filesystem::path dir(fs.out_dir);
    std::filesystem::create_directories(dir);
    const auto write = [&](const std::string& stem, const Image& img) {
      write_image(dir / (name + "-" + stem + ".exr"), img);
      write_image(dir / (name + "-" + stem + ".png"), img);
    };
    write("ref-seed1", ref_a);
    write("ref-seed2", ref_b);
    for (const auto& [method, frame] : lit_frames) {
      std::string stem = "ilf-" + method;  // "ilf-table-32-32-DCP", "ilf-atlas"
      std::replace_if(
          stem.begin(), stem.end(),
          [](char c) { return !std::isalnum(static_cast<unsigned char>(c)); }, '-');
      write(stem, frame);
      // Red where the frame is brighter than the reference, blue where darker: a factor of 2
      // saturates.
      Image ratio(fs.width, fs.height);
      for (std::size_t i = 0; i < n; ++i) {
        const float r = std::log2(std::max(luminance(frame.pixels[i]), 1e-6f) /
                                  std::max(luminance(ref_a.pixels[i]), 1e-6f));
        ratio.pixels[i] = Rgb(std::clamp(r, 0.0f, 1.0f), 0.0f, std::clamp(-r, 0.0f, 1.0f));
      }
      write_image(dir / (name + "-" + stem + "-ratio.png"), ratio);
    }
    Image mask(fs.width, fs.height);  // white: objects; grey: background seen; red: hidden
    for (std::size_t i = 0; i < n; ++i)
      mask.pixels[i] = object_px[i]                 ? Rgb(1.0f)
                       : sights[i] == Sight::Hidden ? Rgb(0.8f, 0.0f, 0.0f)
                                                    : Rgb(0.2f);
    write_image(dir / (name + "-pixels.png"), mask);
    std::fprintf(stderr, "%s frames -> %s\n", name.c_str(), dir.c_str());
  }
}

// A capture's probes, with its progress on stderr.
std::vector<LightProbe> probes_shown(const PathTracer& tracer, const Bounds3& region,
                                     const Grid& grid, const Settings& s, const std::string& room) {
  Progress progress;
  const ProgressLine line(room + ": " + grid_name(grid) + " probes", "samples", progress);
  return capture::render_probes(tracer, capture::probe_grid(region, grid),
                                {s.width, s.height, s.spp, 1, &progress});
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
  bool dcp_mode = false, frames = false, frames_only = false;
  FrameSettings fs;
  std::string frame_res = "320x180";
  app.add_flag("--dcp", dcp_mode,
               "Also DCP at the held-out points: the main light dimmed to 40 % and moved, "
               "against new path traces under each state (both representations)");
  app.add_flag("--frames", frames,
               "Also ILF-lit frames of the room's objects (deploy/scenes/<room>/objects.json) "
               "against two reference path traces (rooms without objects are skipped)");
  app.add_flag("--frames-only", frames_only,
               "Only the frames: probes and both builds, no held-out points");
  app.add_option("--frame-res", frame_res, "Frame resolution WxH")->capture_default_str();
  app.add_option("--frame-spp", fs.spp, "Samples per pixel of every frame")->capture_default_str();
  app.add_option("--frame-bin", fs.bin, "Block size of the binned frame comparison")
      ->capture_default_str();
  app.add_option("--frame-camera", fs.camera, "Camera of the objects file or the scene")
      ->capture_default_str();
  app.add_option("--frames-out", fs.out_dir, "Write the frames (EXR and PNG) to this folder");
  CLI11_PARSE(app, argc, argv);
  if (frames_only) frames = true;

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
    if (std::sscanf(frame_res.c_str(), "%dx%d", &fs.width, &fs.height) != 2 || fs.width <= 0 ||
        fs.height <= 0 || fs.spp <= 0 || fs.bin <= 0)
      throw std::invalid_argument("bad --frame-res, --frame-spp or --frame-bin");
    if (frames_only && (dcp_mode || probe_counts))
      throw std::invalid_argument(
          "--frames-only leaves out the held-out points: no --dcp, "
          "--probe-counts");
    std::vector<Grid> sweep;
    if (probe_counts)
      for (const std::string& g : split(sweep_grids))
        sweep.push_back(parse_grid(g));
    std::vector<std::string> room_names = split(rooms);
    const bool sweep_only = probe_counts && std::find(room_names.begin(), room_names.end(),
                                                      sweep_room) == room_names.end();
    if (sweep_only) room_names.push_back(sweep_room);

    if (frames_only)
      std::printf("probes %s at %dx%d, %d spp (seed 1); frames only\n\n", grid.c_str(), s.width,
                  s.height, s.spp);
    else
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
      if (frames_only) {
        const auto t0 = std::chrono::steady_clock::now();
        const auto probes = probes_shown(tracer, region, s.grid, s, name);
        std::fprintf(stderr, "%s: %s probes in %.1f s\n", name.c_str(), grid_name(s.grid).c_str(),
                     seconds_since(t0));
        std::vector<Built> built;
        for (const auto r : {ilf::Representation::Table, ilf::Representation::Atlas})
          built.push_back(build(probes, room, r, s));
        std::vector<const Built*> ptrs;
        for (const Built& b : built)
          ptrs.push_back(&b);
        run_frames(name, room, ptrs, fs);
        std::fprintf(stderr, "%s: done in %.1f s\n", name.c_str(), seconds_since(t_room));
        continue;
      }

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
      {
        Progress truths;
        truths.expect(points.size());
        const ProgressLine truths_line(name + ": held-out truths", "points", truths);
        for (std::size_t i = 0; i < points.size(); ++i, truths.advance()) {
          HeldOut& h = points[i];
          const std::uint64_t index = 1000 + i;
          h.truth = capture::render_probe(tracer, h.at, {s.width, s.height, s.truth_spp, 2}, index);
          h.second =
              capture::render_probe(tracer, h.at, {s.width, s.height, s.truth_spp, 3}, index);
          h.probe = capture::render_probe(tracer, h.at, {s.width, s.height, s.spp, 4}, index);
          h.truth_c = box_downsample(h.truth, s.compare_width, s.compare_height);
          h.second_c = box_downsample(h.second, s.compare_width, s.compare_height);
          h.probe_c = box_downsample(h.probe, s.compare_width, s.compare_height);
          h.emitters = emitter_pixels(render, h.at, s.compare_width, s.compare_height);
        }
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
        const auto probes = probes_shown(tracer, region, g, s, name);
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
          const bool glossy = b.ilf.ilf.atlas != nullptr && !b.ilf.ilf.atlas->glossy.empty();
          out.rows.emplace_back(std::move(b), m);
          if (glossy) {  // the same probes fused as if every surface were Lambertian
            Built plain = build(probes, room, ilf::Representation::Atlas, s, false);
            const Score pm = evaluate(plain, points, keeps, models, s, label, per_point, nullptr);
            csv.row(series, name, g, plain.name, pm, out.floor, NAN, NAN, plain.mib);
            out.rows.emplace_back(std::move(plain), pm);
          }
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
        std::vector<const Built*> builds;
        for (const auto& row : main_run.rows)
          builds.push_back(&row.first);
        if (dcp_mode) {
          std::printf("\n");
          run_dcp(name, room, points, builds, s, mask_models, per_point, diagnose);
        }
        if (frames) {
          std::printf("\n");
          run_frames(name, room, builds, fs);
        }
        if (dcp_mode || frames) std::printf("\n");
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
