// DCP accuracy against new captures (DESIGN.md §6), with the noise floor beside every figure,
// and DCP run time against error as its parameters vary. Prints CSV on stdout and writes a
// PNG plot of time against error.
//
// Run: build/release/tests/bench/bench_dcp_accuracy [--rooms simple-room,uneven-room]
//      [--grid 6x2x6] [--res 64x32] [--spp 128] [--plot out/dcp-accuracy.png]
//
// For each room: capture under the initial state (seed 1); for the spot moved in 1 m steps
// along +X from x = 0 to 5 and for five intensities (20–100 %), predict with DCP and compare
// with a new capture under the changed state (seed 2) on the entries that see walls in both;
// the noise floor compares that capture with a third (seed 3). Then, for the move to x = 3,
// UPoint count, bounces, light samples and the wall points per pixel of the capture's views
// vary one at a time. uneven-room is also run with
// low-resolution geometry (its pillars and ridge left out of what DCP sees).
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/render/scene_loader.hpp>

#include <CLI/CLI.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <sstream>

namespace {

using namespace tilf;

struct Settings {
  std::array<int, 3> grid{6, 2, 6};
  capture::ProbeSettings probe{64, 32, 128, 1};
  ilf::BuildOptions build{};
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

    std::vector<std::shared_ptr<const ilf::Ilf>> truth, second;
    for (const Case& c : cases) {
      truth.push_back(capture_ilf(room, c.state, s, 2));
      second.push_back(capture_ilf(room, c.state, s, 3));
    }
    for (const auto& [suffix, geometry] : geometries) {
      ilf::Dcp dcp(s0, geometry, initial, {});
      // Back to the captured model between cases (its fitted position, not the scene's).
      const LightState reset = spot(dcp.lights().front().position, base);
      for (std::size_t i = 0; i < cases.size(); ++i) {
        dcp.apply(reset);
        const ilf::DcpResult r = dcp.apply(cases[i].state);
        const ilf::Ilf pred = dcp.snapshot().materialize();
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
    for (const int v : {0, 1, 2, 3, 4, 6}) {  // 0: the model read unblurred, no views
      ilf::DcpOptions o;
      o.view_subsamples = v;
      run("view_subsamples", std::to_string(v), o);
    }
  }
  plot(points, plot_path);
  return 0;
}
