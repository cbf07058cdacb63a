// Real probe capture end to end on the camera simulator: an ILF built from probes recovered
// from simulated mirror-ball brackets (merge + unwrap, masks) against the ILF built from ideal
// probes path-traced at the same points, both read at seeded held-out points and compared with
// probes path-traced there. Prints, per representation, the relative L1 of each beside the
// truth's second-seed noise floor, and their ratio (the acceptance: within 1.5x).
// Walls only: pixels of the room's emitters (luminance above 5) are left out of both sums.
//   bench_probe_capture [--grid 3x2x2] [--photo-size 384] [--photo-spp 16]
//                       [--truth-spp 512] [--points 4] [--blind-spot 30] [--recovered-response]
// Measured (2 cores, about 60 s), atlas / table ratios: --recovered-response (tilf's Debevec,
// one scale fitted over the walls) 1.35x / 1.13x; the true response 1.37x / 1.14x; noise floor
// 0.045. The photograph's size is what matters (docs/capture.md): 384 pixels is above the 350
// that resolve a 64x32 probe over the ball's valid field (mirror_ball_radius_needed); at 192
// (recovered response) 1.56x / 1.22x, 256 1.45x / 1.16x, 512 1.31x / 1.11x.
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/render/progress.hpp>
#include <tilf/render/scene_loader.hpp>

#include <CLI/CLI.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <random>

namespace {

using namespace tilf;
namespace fs = std::filesystem;

struct Settings {
  std::array<int, 3> grid{3, 2, 2};
  int photo_size = 384, photo_spp = 16, width = 64, height = 32, truth_spp = 512, points = 4;
  bool recovered_response = false;
  float blind_spot = 30.0f;
};

constexpr float kEmitter = 5.0f;  // luminance above which a pixel sees a lamp, not a wall

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// One probe as the capture pipeline recovers it: photographed, exposed, merged, unwrapped.
// recovered: the camera's curve recovered from the first bracket and kept for the others, as
// docs/capture.md has a user do (nullopt until then).
LightProbe recovered_probe(const PathTracer& tracer, const Vec3& at, int index, const Settings& s,
                           const fs::path& dir, std::optional<capture::CameraResponse>& recovered) {
  capture::MirrorBallShot shot;
  shot.centre = at;
  shot.radius = 0.025f;
  shot.size = s.photo_size;
  shot.spp = s.photo_spp;
  shot.seed = static_cast<std::uint64_t>(index) + 11;
  const Image radiance = capture::render_mirror_ball(tracer, shot);
  const capture::SensorModel sensor;
  const auto times =
      capture::bracket_times(capture::metered_exposure(radiance, sensor), {-6, -4, -2, 0, 2, 4});
  const capture::Bracket b = capture::write_simulated_bracket(radiance, times, sensor, shot.seed,
                                                              dir / std::to_string(index), "photo");
  if (s.recovered_response && !recovered)
    recovered = capture::calibrate_response(b, capture::ResponseMethod::Debevec);
  const capture::CameraResponse response =
      s.recovered_response ? *recovered : capture::simulated_response(sensor);
  const capture::HdrImage hdr = capture::merge_bracket(b, response);
  capture::UnwrapSpec spec;
  spec.view_dir = shot.view_dir;
  spec.width = s.width;
  spec.height = s.height;
  spec.circle = capture::ball_circle(shot);
  spec.ball_distance = shot.distance / shot.radius;
  spec.blind_spot_deg = s.blind_spot;
  const capture::UnwrappedProbe u = capture::unwrap_probe(hdr.image, spec, "probe");
  LightProbe p;
  p.id = index;
  p.position = at;
  p.image = u.image;
  p.valid = u.valid;
  return p;
}

double relative_l1(const Image& pred, const Image& truth) {
  double num = 0.0, den = 0.0;
  for (int y = 0; y < truth.height; ++y) {
    const double sa = latlong_pixel_solid_angle(y, truth.width, truth.height);
    for (int x = 0; x < truth.width; ++x) {
      if (luminance(truth.at(x, y)) > kEmitter) continue;
      for (int c = 0; c < 3; ++c) {
        num += sa * std::abs(pred.at(x, y)[c] - truth.at(x, y)[c]);
        den += sa * truth.at(x, y)[c];
      }
    }
  }
  return num / den;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"ILF from recovered (simulated-camera) probes against the ILF from ideal probes"};
  Settings s;
  std::string grid = "3x2x2";
  app.add_option("--grid", grid, "Probe grid")->capture_default_str();
  app.add_option("--photo-size", s.photo_size)->capture_default_str();
  app.add_option("--photo-spp", s.photo_spp)->capture_default_str();
  app.add_option("--truth-spp", s.truth_spp)->capture_default_str();
  app.add_option("--blind-spot", s.blind_spot)->capture_default_str();
  app.add_option("--points", s.points, "Held-out points")->capture_default_str();
  app.add_flag("--recovered-response", s.recovered_response,
               "Merge with the Debevec curve recovered from the first bracket (one global scale "
               "fitted) instead of the simulated camera's true curve");
  CLI11_PARSE(app, argc, argv);
  std::sscanf(grid.c_str(), "%dx%dx%d", &s.grid[0], &s.grid[1], &s.grid[2]);

  const Scene room = load_scene(fs::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
  const EmbreeDevice device;
  const RenderScene rs(device, room);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const std::vector<Vec3> positions = capture::probe_grid(room.capture_region, s.grid);
  const fs::path dir = fs::temp_directory_path() / "bench_probe_capture";
  fs::remove_all(dir);

  auto t0 = std::chrono::steady_clock::now();
  Progress progress;
  const std::vector<LightProbe> ideal = [&] {
    const ProgressLine line("ideal probes", "samples", progress);
    return capture::render_probes(tracer, positions, {s.width, s.height, 256, 1, &progress});
  }();
  std::printf("ideal probes: %zu at %dx%d, 256 spp, %.1f s\n", ideal.size(), s.width, s.height,
              seconds_since(t0));
  t0 = std::chrono::steady_clock::now();
  std::vector<LightProbe> recovered;
  std::optional<capture::CameraResponse> response;
  double valid = 0.0;
  Progress photographed;
  photographed.expect(positions.size());
  {
    const ProgressLine line("photographed probes", "probes", photographed);
    for (std::size_t i = 0; i < positions.size(); ++i, photographed.advance()) {
      recovered.push_back(
          recovered_probe(tracer, positions[i], static_cast<int>(i), s, dir, response));
      valid += static_cast<double>(
                   std::count(recovered.back().valid.begin(), recovered.back().valid.end(), 1)) /
               static_cast<double>(recovered.back().valid.size());
    }
  }
  if (s.recovered_response) {
    // A recovered response knows radiance up to one factor: the one that matches the ideal
    // probes' total over the walls (what a photographed grey card would fix; a lamp clipped in
    // every frame holds only a lower bound).
    double a = 0.0, b = 0.0;
    for (std::size_t i = 0; i < ideal.size(); ++i)
      for (std::size_t p = 0; p < ideal[i].image.size(); ++p)
        if (recovered[i].valid[p] != 0 && luminance(ideal[i].image.pixels[p]) <= kEmitter) {
          a += luminance(recovered[i].image.pixels[p]);
          b += luminance(ideal[i].image.pixels[p]);
        }
    for (LightProbe& p : recovered)
      for (Rgb& c : p.image.pixels)
        c *= static_cast<float>(b / a);
  }
  std::printf(
      "recovered probes: %zu from %dpx mirror-ball brackets (%d spp), %.1f s, %.1f %% of "
      "pixels valid\n",
      recovered.size(), s.photo_size, s.photo_spp, seconds_since(t0),
      100.0 * valid / static_cast<double>(recovered.size()));

  std::mt19937 rng(7);
  std::vector<Vec3> held;
  const Bounds3& r = room.capture_region;
  for (int i = 0; i < s.points; ++i) {
    Vec3 p;
    for (int k = 0; k < 3; ++k)
      p[k] = std::uniform_real_distribution<float>(r.lo[k], r.hi[k])(rng);
    held.push_back(p);
  }
  std::vector<Image> truth, truth2;
  for (std::size_t i = 0; i < held.size(); ++i) {
    truth.push_back(
        capture::render_probe(tracer, held[i], {s.width, s.height, s.truth_spp, 101}, i));
    truth2.push_back(
        capture::render_probe(tracer, held[i], {s.width, s.height, s.truth_spp, 202}, i));
  }
  double floor = 0.0;
  for (std::size_t i = 0; i < held.size(); ++i)
    floor += relative_l1(truth2[i], truth[i]) / static_cast<double>(held.size());

  std::printf("%-8s %12s %12s %8s %12s\n", "repr", "ideal L1", "recovered L1", "ratio",
              "noise floor");
  for (const auto repr : {ilf::Representation::Table, ilf::Representation::Atlas}) {
    ilf::BuildOptions o;
    o.representation = repr;
    const ilf::StaticIlf a = ilf::build_static_ilf(ideal, room, o);
    const ilf::StaticIlf b = ilf::build_static_ilf(recovered, room, o);
    double ea = 0.0, eb = 0.0;
    for (std::size_t i = 0; i < held.size(); ++i) {
      const Image sa = box_downsample(
          ilf::slice_at(a.ilf, held[i], 4 * s.width, 4 * s.height, false), s.width, s.height);
      const Image sb = box_downsample(
          ilf::slice_at(b.ilf, held[i], 4 * s.width, 4 * s.height, false), s.width, s.height);
      ea += relative_l1(sa, truth[i]) / static_cast<double>(held.size());
      eb += relative_l1(sb, truth[i]) / static_cast<double>(held.size());
    }
    std::printf("%-8s %12.4f %12.4f %8.2f %12.4f\n",
                repr == ilf::Representation::Table ? "table" : "atlas", ea, eb, eb / ea, floor);
  }
  return 0;
}
