// DCP accuracy against new captures (DESIGN.md §6), with the noise floor beside every figure,
// and DCP run time against error as its parameters vary. Prints CSV on stdout and writes a
// PNG plot of time against error.
//
// Run: build/release/tests/bench/bench_dcp_accuracy [--rooms simple-room,uneven-room]
//      [--grid 6x2x6] [--res 64x32] [--spp 128] [--plot out/dcp-accuracy.png]
//      [--scene-lights] [--cases x=2,40%] [--diagnose] (--help for the rest)
//
// At 128 spp the noise floor hides DCP's own error; to see it, make the noise small on a
// coarse capture: --grid 3x1x3 --res 32x16 --face-res 16 --dir-res 16 --spp 2048
// --scene-lights (the scene's lights as the models, so that SLF's error stays out).
//
// For each room: capture under the initial state (seed 1); for the spot moved in 1 m steps
// along +X from x = 0 to 5 and for five intensities (20–100 %), predict with DCP and compare
// with a new capture under the changed state (seed 2) on the entries that see walls in both;
// the noise floor compares that capture with a third (seed 3). Then, for the move to x = 3,
// UPoint count, bounces, light samples and the wall points per pixel of the capture's views
// vary one at a time. uneven-room is also run with
// low-resolution geometry (its pillars and ridge left out of what DCP sees).
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/render/progress.hpp>
#include <tilf/render/scene_loader.hpp>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <span>
#include <sstream>

namespace {

using namespace tilf;

struct Settings {
  std::array<int, 3> grid{6, 2, 6};
  capture::ProbeSettings probe{64, 32, 128, 1};
  ilf::BuildOptions build{};
  bool scene_lights = false;  // the scene's lights as the models: DCP judged without SLF
};

std::shared_ptr<const ilf::Ilf> capture_ilf(const Scene& room, const LightState& state,
                                            const Settings& s, std::uint64_t seed) {
  Scene lit = room;
  apply_light_state(lit, state);
  const EmbreeDevice device;
  const RenderScene render(device, lit);
  const BlackIncidentLight black;
  const PathTracer tracer(render, black);
  capture::ProbeSettings ps = s.probe;
  ps.seed = seed;
  const std::vector<LightProbe> probes =
      capture::render_probes(tracer, capture::probe_grid(room.capture_region, s.grid), ps);
  if (s.scene_lights)
    return std::make_shared<const ilf::Ilf>(ilf::build_ilf(probes, room, lit.lights, s.build));
  return std::make_shared<const ilf::Ilf>(ilf::build_static_ilf(probes, room, s.build).ilf);
}

LightState spot(std::optional<Vec3> position, std::optional<float> intensity) {
  LightChange c;
  c.id = "spot";
  c.position = position;
  c.intensity = intensity;
  return LightState{{c}};
}

struct Point {
  std::string series;
  double ms, nrmse;
};

// The albedo DCP read from the capture against the scene's, per surface (stderr): mean and
// RMS of the relative luminance error over the surface's UPoints.
void print_albedo(const std::string& label, const Scene& room, const ilf::Dcp& dcp) {
  const auto upoints = dcp.upoints();
  const auto albedo = dcp.albedo();
  for (std::size_t f = 0; f < room.surfaces.size(); ++f) {
    const Surface& surface = room.surfaces[f];
    const float truth = luminance(room.materials[surface.material]->diffuse_albedo(Vec2(0.5f)));
    double sum = 0.0, sum_sq = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < upoints.size(); ++i) {
      if (upoints[i].surface != static_cast<int>(f) || !(truth > 0.0f)) continue;
      const double rel = luminance(albedo[i]) / truth - 1.0;
      sum += rel, sum_sq += rel * rel, ++n;
    }
    if (n == 0) continue;
    std::fprintf(stderr, "%s albedo %-10s %5zu upoints: mean error %+6.1f %%, rms %5.1f %%\n",
                 label.c_str(), surface.name.c_str(), n, 100.0 * sum / static_cast<double>(n),
                 100.0 * std::sqrt(sum_sq / static_cast<double>(n)));
  }
}

// The captured light models beside the scene's lights they stand for (stderr).
void print_lights(const std::string& label, const Scene& room, std::span<const Light> models) {
  for (const Light& m : models) {
    const Light* truth = room.find_light(m.id);
    for (const Light* l : {&m, truth}) {
      if (l == nullptr) continue;
      const Rgb flux = l->scaled_emission();
      std::fprintf(
          stderr,
          "%s %s %-6s %-8s at (%.3f, %.3f, %.3f) axis (%.3f, %.3f, %.3f) emission %.4g "
          "cone %.2f deg falloff %.3f radius %.3f\n",
          label.c_str(), l == &m ? "model" : "scene", l->id.c_str(),
          l->type == LightType::Spot ? "spot" : (l->type == LightType::Rect ? "rect" : "point"),
          l->position.x, l->position.y, l->position.z, l->direction.x, l->direction.y,
          l->direction.z, luminance(flux), glm::degrees(l->cone_angle), l->falloff, l->radius);
    }
  }
}

// Where a prediction's error lies (stderr), per surface the entries see in the captured room
// (also those left out of DCP's geometry): their share of the squared luminance error and the
// bias of their mean.
void print_by_surface(const std::string& label, const Scene& room, const ilf::Ilf& pred,
                      const ilf::Ilf& truth) {
  const std::size_t m = room.surfaces.size();
  std::vector<double> sq(m, 0.0), p(m, 0.0), g(m, 0.0), n(m, 0.0);
  double total = 0.0;
  for (std::size_t e = 0; e < pred.table.size(); ++e) {
    const int f = truth.hits[e].surface;
    if (!ilf::judged_wall(pred, truth, e) || f < 0 || f >= static_cast<int>(m)) continue;
    const double pl = luminance(pred.table[e]), gl = luminance(truth.table[e]);
    if (!std::isfinite(pl) || !std::isfinite(gl)) continue;
    const auto k = static_cast<std::size_t>(f);
    sq[k] += (pl - gl) * (pl - gl), p[k] += pl, g[k] += gl, n[k] += 1.0;
    total += (pl - gl) * (pl - gl);
  }
  for (std::size_t k = 0; k < m; ++k) {
    if (n[k] == 0.0) continue;
    std::fprintf(stderr, "%s %-10s %7.0f entries: %5.1f %% of the squared error, bias %+5.1f %%\n",
                 label.c_str(), room.surfaces[k].name.c_str(), n[k],
                 100.0 * sq[k] / std::max(total, 1e-30),
                 100.0 * (p[k] / std::max(g[k], 1e-30) - 1.0));
  }
}

// The same by what the model says the change did to each entry (stderr): darker (the model
// falls below 0.7×), brighter (above 1.4×) or similar. Beside the bias of the prediction, the
// bias the purely additive propagation (capture + model change) would have had.
void print_by_change(const std::string& label, const ilf::Snapshot& before,
                     const ilf::Snapshot& after, const ilf::Ilf& pred, const ilf::Ilf& truth,
                     const ilf::Ilf& captured) {
  std::array<double, 3> sq{}, bias{}, additive{}, sum_truth{}, n{};
  double total = 0.0;
  for (std::size_t e = 0; e < pred.table.size(); ++e) {
    if (!ilf::judged_wall(pred, truth, e)) continue;
    const double m0 = luminance(before.model(e)), m1 = luminance(after.model(e));
    const std::size_t k = m1 < 0.7 * m0 ? 0 : (m1 > 1.4 * m0 ? 2 : 1);
    const double pl = luminance(pred.table[e]), gl = luminance(truth.table[e]);
    const double cl = luminance(captured.table[e]);
    if (!std::isfinite(pl) || !std::isfinite(gl) || !std::isfinite(cl)) continue;
    sq[k] += (pl - gl) * (pl - gl), bias[k] += pl - gl, n[k] += 1.0, sum_truth[k] += gl;
    additive[k] += cl + (m1 - m0) - gl;
    total += (pl - gl) * (pl - gl);
  }
  const std::array<const char*, 3> names = {"darker", "similar", "brighter"};
  for (std::size_t k = 0; k < 3; ++k) {
    if (n[k] == 0.0) continue;
    const double g = std::max(sum_truth[k], 1e-30);
    std::fprintf(stderr,
                 "%s %-8s %7.0f entries: %5.1f %% of the squared error, bias %+5.1f %% "
                 "(additive: %+5.1f %%)\n",
                 label.c_str(), names[k], n[k], 100.0 * sq[k] / std::max(total, 1e-30),
                 100.0 * bias[k] / g, 100.0 * additive[k] / g);
  }
}

void print_row(const std::string& room, const std::string& kind, const std::string& value,
               const ilf::ErrorMetrics& m, const ilf::ErrorMetrics& floor, double ms) {
  std::printf("%s,%s,%s,%.4f,%.3f,%.5f,%.4f,%.3f,%.5f,%.3f\n", room.c_str(), kind.c_str(),
              value.c_str(), m.nrmse_luma, m.mape, m.rmse_max, floor.nrmse_luma, floor.mape,
              floor.rmse_max, ms);
  std::fflush(stdout);
}

void plot(const std::vector<Point>& points, const std::string& path) {
  if (points.empty() || path.empty()) return;
  const int w = 800, h = 500, m = 60;
  cv::Mat img(h, w, CV_8UC3, cv::Scalar(255, 255, 255));
  double lo_t = 1e9, hi_t = 0, hi_e = 0;
  for (const Point& p : points) {
    lo_t = std::min(lo_t, p.ms), hi_t = std::max(hi_t, p.ms), hi_e = std::max(hi_e, p.nrmse);
  }
  lo_t = std::log10(std::max(lo_t, 1e-3)) - 0.1, hi_t = std::log10(std::max(hi_t, 1e-3)) + 0.1;
  const auto px = [&](const Point& p) {
    const double x = (std::log10(std::max(p.ms, 1e-3)) - lo_t) / (hi_t - lo_t);
    const double y = p.nrmse / (1.1 * hi_e);
    return cv::Point(m + static_cast<int>(x * (w - 2 * m)),
                     h - m - static_cast<int>(y * (h - 2 * m)));
  };
  cv::rectangle(img, {m, m}, {w - m, h - m}, cv::Scalar(0, 0, 0));
  cv::putText(img, "DCP time per move (ms, log) vs NRMSE", {m, m - 20}, cv::FONT_HERSHEY_SIMPLEX,
              0.6, cv::Scalar(0, 0, 0));
  const cv::Scalar colours[] = {{200, 60, 40}, {40, 160, 40}, {40, 60, 200}, {150, 40, 150},
                                {0, 140, 220}, {120, 120, 0}, {90, 90, 90},  {0, 0, 0}};
  constexpr std::size_t kColours = std::size(colours);
  std::vector<std::string> series;
  for (const Point& p : points) {
    auto it = std::find(series.begin(), series.end(), p.series);
    if (it == series.end()) series.push_back(p.series), it = series.end() - 1;
    const cv::Scalar c = colours[static_cast<std::size_t>(it - series.begin()) % kColours];
    cv::circle(img, px(p), 5, c, cv::FILLED);
  }
  for (std::size_t i = 0; i < series.size(); ++i)
    cv::putText(img, series[i], {w - m - 220, m + 20 + 20 * static_cast<int>(i)},
                cv::FONT_HERSHEY_SIMPLEX, 0.5, colours[i % kColours]);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.2g ms .. %.2g ms, NRMSE 0 .. %.3g", std::pow(10, lo_t),
                std::pow(10, hi_t), 1.1 * hi_e);
  cv::putText(img, buf, {m, h - 20}, cv::FONT_HERSHEY_SIMPLEX, 0.5, cv::Scalar(0, 0, 0));
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  cv::imwrite(path, img);
  std::fprintf(stderr, "plot -> %s\n", path.c_str());
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app("DCP accuracy against new captures");
  std::string rooms = "simple-room,uneven-room", grid = "6x2x6", res = "64x32",
              plot_path = "out/dcp-accuracy.png";
  Settings s;
  bool sweep = true;
  app.add_option("--rooms", rooms);
  app.add_option("--grid", grid);
  app.add_option("--res", res);
  app.add_option("--spp", s.probe.spp);
  app.add_option("--face-res", s.build.face_res);
  app.add_option("--dir-res", s.build.dir_res);
  app.add_option("--plot", plot_path);
  app.add_flag("!--no-sweep", sweep, "Skip the parameter sweep");
  app.add_flag("--scene-lights", s.scene_lights,
               "Use the scene's lights as the models instead of those SLF finds");
  ilf::DcpOptions dcp_options;
  app.add_option("--upoints", dcp_options.upoints, "DCP's UPoints for the cases");
  app.add_option("--albedo-rounds", dcp_options.albedo_rounds,
                 "DCP's albedo refits with every bounce read through the views, for the cases");
  app.add_flag("!--no-calibrate", dcp_options.calibrate_emission,
               "Keep the light models' emission as captured (DcpOptions::calibrate_emission)");
  app.add_option("--view-subsamples", dcp_options.view_subsamples,
                 "DCP's wall points per probe pixel side for the cases");
  std::string only;
  app.add_option("--cases", only, "Only the cases whose value is listed, e.g. x=2,40%");
  bool diagnose = false;
  app.add_flag("--diagnose", diagnose,
               "Print (stderr) the fitted albedo's error and where each prediction's error lies");
  CLI11_PARSE(app, argc, argv);
  std::sscanf(grid.c_str(), "%dx%dx%d", &s.grid[0], &s.grid[1], &s.grid[2]);
  std::sscanf(res.c_str(), "%dx%d", &s.probe.width, &s.probe.height);

  std::printf(
      "room,kind,value,nrmse,mape_percent,rmse_over_max,floor_nrmse,floor_mape_percent,"
      "floor_rmse_over_max,dcp_ms\n");
  std::vector<Point> points;
  std::stringstream list(rooms);
  for (std::string name; std::getline(list, name, ',');) {
    const Scene room =
        load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/" + name + "/scene.json");
    const LightState initial = current_light_state(room);
    const auto s0 = capture_ilf(room, initial, s, 1);
    if (s0->lights.empty()) {
      std::fprintf(stderr, "%s: the probes found no light; use a denser --grid\n", name.c_str());
      return 1;
    }
    const Vec3 start = room.find_light("spot")->position;
    const float base = room.find_light("spot")->intensity;

    std::vector<std::pair<std::string, Scene>> geometries = {{"", room}};
    if (name == "uneven-room") {  // DCP given only the box of the room
      Scene low = room;
      std::erase_if(low.surfaces, [](const Surface& f) {
        return f.name == "pillar1" || f.name == "pillar2" || f.name == "ridge";
      });
      geometries.emplace_back("-lowres", low);
    }
    struct Case {
      std::string kind, value;
      LightState state;
    };
    std::vector<Case> cases;
    for (int x = 0; x <= 5; ++x)
      cases.push_back(
          {"move", "x=" + std::to_string(x), spot(start + Vec3(static_cast<float>(x), 0, 0), {})});
    for (int k = 1; k <= 5; ++k)
      cases.push_back({"intensity", std::to_string(20 * k) + "%", spot({}, base * 0.2f * k)});

    if (!only.empty()) {
      const std::string wanted = "," + only + ",";
      std::erase_if(cases, [&](const Case& c) {
        return wanted.find("," + c.value + ",") == std::string::npos;
      });
      sweep = sweep && cases.size() > 3 && cases[3].value == "x=3";  // the sweep's case
    }
    std::vector<std::shared_ptr<const ilf::Ilf>> truth, second;
    {  // the new captures are most of the run: shown as they go
      Progress progress;
      progress.expect(2 * cases.size());
      const ProgressLine line(name + ": new captures", "captures", progress);
      for (const Case& c : cases) {
        truth.push_back(capture_ilf(room, c.state, s, 2));
        progress.advance();
        second.push_back(capture_ilf(room, c.state, s, 3));
        progress.advance();
      }
    }
    for (const auto& [suffix, geometry] : geometries) {
      ilf::Dcp dcp(s0, geometry, initial, dcp_options);
      if (diagnose) {
        print_lights(name + suffix, room, dcp.lights());
        print_albedo(name + suffix, geometry, dcp);
      }
      // Back to the captured model between cases (its fitted position, not the scene's).
      const LightState reset = spot(dcp.lights().front().position, base);
      for (std::size_t i = 0; i < cases.size(); ++i) {
        dcp.apply(reset);
        const ilf::Snapshot before = dcp.snapshot();
        const ilf::DcpResult r = dcp.apply(cases[i].state);
        const ilf::Ilf pred = dcp.snapshot().materialize();
        if (diagnose) {
          const std::string label = name + suffix + " " + cases[i].value;
          print_by_surface(label, room, pred, *truth[i]);  // the truth's surfaces
          print_by_change(label, before, dcp.snapshot(), pred, *truth[i], *s0);
          const ilf::ErrorMetrics still = ilf::compare(*s0, *truth[i], true);
          const ilf::ErrorMetrics unchanged = ilf::compare(dcp.snapshot().materialize(), *s0, true);
          std::fprintf(stderr,
                       "%s the capture itself: NRMSE %.4f against the new capture; the "
                       "prediction against the capture: NRMSE %.4f\n",
                       label.c_str(), still.nrmse_luma, unchanged.nrmse_luma);
          // The light models alone, read through the views, without the captured texture:
          // how well the model explains the capture (then) and the new capture (now).
          const auto model_only = [&](const ilf::Snapshot& at) {
            ilf::Ilf out = pred;
            for (std::size_t e = 0; e < out.table.size(); ++e)
              if (out.hits[e].kind == ilf::HitKind::Wall) out.table[e] = at.model(e);
            return out;
          };
          const ilf::ErrorMetrics then = ilf::compare(model_only(before), *s0, true);
          const ilf::ErrorMetrics now = ilf::compare(model_only(dcp.snapshot()), *truth[i], true);
          std::fprintf(stderr,
                       "%s the model alone: NRMSE %.4f (MAPE %.2f %%) against the capture "
                       "before the change, %.4f (MAPE %.2f %%) against the new capture\n",
                       label.c_str(), then.nrmse_luma, then.mape, now.nrmse_luma, now.mape);
        }
        print_row(name + suffix, cases[i].kind, cases[i].value, ilf::compare(pred, *truth[i], true),
                  ilf::compare(*second[i], *truth[i], true), r.seconds * 1e3);
      }
    }
    if (!sweep) continue;
    // Time against error for the move to x = 3 (case 3).
    const auto run = [&](const std::string& param, const std::string& value,
                         const ilf::DcpOptions& o) {
      ilf::Dcp dcp(s0, room, initial, o);
      const LightState reset = spot(dcp.lights().front().position, base);
      double best = 1e9;
      ilf::DcpResult r;
      for (int rep = 0; rep < 5; ++rep) {  // the fastest of five: the machine is shared
        dcp.apply(reset);
        r = dcp.apply(cases[3].state);
        best = std::min(best, r.seconds * 1e3);
      }
      const ilf::ErrorMetrics m = ilf::compare(dcp.snapshot().materialize(), *truth[3], true);
      print_row(name, "sweep-" + param, value, m, ilf::compare(*second[3], *truth[3], true), best);
      points.push_back({name + " " + param, best, m.nrmse_luma});
    };
    for (const int n : {512, 1024, 2048, 4096, 8192}) {
      ilf::DcpOptions o;
      o.upoints = n;
      run("upoints", std::to_string(n), o);
    }
    for (const int b : {0, 1, 2, 4, 8}) {
      ilf::DcpOptions o;
      o.solve.max_bounces = b;
      run("bounces", std::to_string(b), o);
    }
    for (const int l : {1, 4, 16}) {
      ilf::DcpOptions o;
      o.light_samples = l;
      run("light_samples", std::to_string(l), o);
    }
    for (const int v : {0, 1, 2, 3, 4, 6, 8}) {  // 0: the model read unblurred, no views
      ilf::DcpOptions o;
      o.view_subsamples = v;
      run("view_subsamples", std::to_string(v), o);
    }
  }
  plot(points, plot_path);
  return 0;
}
