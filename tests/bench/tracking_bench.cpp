// Tracking speed (DESIGN.md §8: AprilTag tracking at 1280x720 ≥ 60 frames/s on one core):
// detection + pose + brightness + change detection per frame of the studio's synthetic
// footage at 640x480 and 1280x720, at quad_decimate 1 and 2, one thread; and the end-to-end
// latency from the first frame showing a change to its emission. Run:
// build/release/tests/bench/bench_tracking
#include <benchmark/benchmark.h>
#include <nlohmann/json.hpp>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/tracking/footage_markers.hpp>
#include <tilf/tracking/light_tracker.hpp>

#include <chrono>
#include <map>

namespace {

using namespace tilf;
using namespace tilf::tracking;

const std::string kStudio = TILF_SOURCE_DIR "/deploy/scenes/studio/";

struct Clip {
  TrackingConfig config;
  std::vector<std::vector<std::uint8_t>> frames;  // before and after panel2 dims to 0.6
  int width = 0, height = 0;
};

// Two frames per resolution, rendered once: the benchmark measures tracking, not rendering.
const Clip& clip(int width, int height) {
  static std::map<int, Clip> clips;
  auto it = clips.find(width);
  if (it != clips.end()) return it->second;
  const Scene scene = load_scene(kStudio + "scene.json");
  Clip c;
  c.width = width;
  c.height = height;
  c.config = load_tracking_config(kStudio + "tracking.json");
  c.config.camera.intrinsics =
      intrinsics_from_fov(scene.cameras.at("tracker").fov_y, width, height);
  const nlohmann::json traj = nlohmann::json::parse(R"({"fps": 30, "duration": 0.1,
      "start": {"lights": [{"id": "spot", "position": [0.8, 2.8, 2.0]}]},
      "events": [{"t": 0.05, "light": "panel2", "intensity": 0.6}]})");
  capture::FootageSettings fs;
  fs.width = width;
  fs.height = height;
  fs.spp = 1;
  fs.max_depth = 2;
  fs.static_background = true;
  capture::FootageRenderer r(scene, scene.cameras.at("tracker"), marker_mounts(c.config),
                             capture::parse_trajectory(traj, scene), fs);
  c.frames.push_back(r.render_frame(0));
  c.frames.push_back(r.render_frame(2));
  return clips.emplace(width, std::move(c)).first->second;
}

void BM_TrackFrame(benchmark::State& state) {
  const Clip& c = clip(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  TrackingConfig cfg = c.config;
  cfg.detector.quad_decimate = static_cast<float>(state.range(2));
  cfg.detector.threads = 1;
  LightTracker tracker(cfg);
  const GrayView view{c.width, c.height, c.width, c.frames[0].data()};
  std::int64_t t = 0, sightings = 0;
  for (auto _ : state) {
    const auto r = tracker.process(view, t += 33'333'333);
    sightings += static_cast<std::int64_t>(r.sightings.size());
    benchmark::DoNotOptimize(r);
  }
  state.counters["fps"] =
      benchmark::Counter(static_cast<double>(state.iterations()), benchmark::Counter::kIsRate);
  state.counters["markers/frame"] =
      static_cast<double>(sightings) / static_cast<double>(state.iterations());
}
BENCHMARK(BM_TrackFrame)
    ->ArgNames({"w", "h", "decimate"})
    ->Args({640, 480, 1})
    ->Args({640, 480, 2})
    ->Args({1280, 720, 1})
    ->Args({1280, 720, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

// A tracker warmed up on the "before" frame gets "after" frames until it emits the change:
// frames and milliseconds from the first "after" frame entering to the change leaving.
void BM_ChangeLatency(benchmark::State& state) {
  const Clip& c = clip(static_cast<int>(state.range(0)), static_cast<int>(state.range(1)));
  TrackingConfig cfg = c.config;
  cfg.detector.quad_decimate = static_cast<float>(state.range(2));
  const GrayView before{c.width, c.height, c.width, c.frames[0].data()};
  const GrayView after{c.width, c.height, c.width, c.frames[1].data()};
  double frames = 0.0, ms = 0.0;
  for (auto _ : state) {
    state.PauseTiming();
    LightTracker tracker(cfg);
    std::int64_t t = 0;
    for (int i = 0; i < cfg.thresholds.confirm_frames + cfg.thresholds.settle_frames + 2; ++i)
      tracker.process(before, t += 33'333'333);
    state.ResumeTiming();
    const auto t0 = std::chrono::steady_clock::now();
    int n = 0;
    bool emitted = false;
    while (!emitted && n < 10) {
      ++n;
      for (const auto& e : tracker.process(after, t += 33'333'333).events)
        emitted = emitted || (e.light == "panel2" && e.kind == TrackerEvent::Kind::Change);
    }
    ms += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    frames += n;
  }
  state.counters["latency_frames"] = frames / static_cast<double>(state.iterations());
  state.counters["latency_ms"] = ms / static_cast<double>(state.iterations());
}
BENCHMARK(BM_ChangeLatency)
    ->ArgNames({"w", "h", "decimate"})
    ->Args({1280, 720, 1})
    ->Args({1280, 720, 2})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(20);

}  // namespace
