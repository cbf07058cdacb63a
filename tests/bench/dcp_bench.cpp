// DCP speed (DESIGN.md §8): one light move and one intensity / colour change with 4096 UPoints
// after the one-time precomputation, on the bundled simple-room.
// Run: build/release/tests/bench/bench_dcp
#include <benchmark/benchmark.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/render/scene_loader.hpp>

#include <array>
#include <chrono>
#include <cstdio>
#include <memory>

namespace {

using namespace tilf;

// Speed does not depend on probe noise: a cheap capture, the default table resolution. A move
// also replays the capture's views, so its cost grows with the probes' pixels: 3×1×3 probes,
// and the main job's 6×2×6.
struct Captured {
  Scene room = load_scene(TILF_SOURCE_DIR "/deploy/scenes/simple-room/scene.json");
  std::shared_ptr<const ilf::Ilf> ilf;
  explicit Captured(const std::array<int, 3>& grid) {
    const EmbreeDevice device;
    const RenderScene render(device, room);
    const BlackIncidentLight black;
    const PathTracer tracer(render, black);
    const std::vector<LightProbe> probes = capture::render_probes(
        tracer, capture::probe_grid(room.capture_region, grid), {64, 32, 16, 1});
    ilf = std::make_shared<const ilf::Ilf>(ilf::build_ilf(probes, room, room.lights, {}));
  }
};

const Captured& captured(bool dense = false) {
  static const Captured sparse({3, 1, 3});
  if (!dense) return sparse;
  static const Captured full({6, 2, 6});
  return full;
}

std::unique_ptr<ilf::Dcp> make_dcp(int upoints, benchmark::State& state, bool dense = false) {
  ilf::DcpOptions o;
  o.upoints = upoints;
  const auto t0 = std::chrono::steady_clock::now();
  const Captured& c = captured(dense);
  auto dcp = std::make_unique<ilf::Dcp>(c.ilf, c.room, current_light_state(c.room), o);
  state.counters["precompute_s"] =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return dcp;
}

LightState spot_state(std::optional<Vec3> position, std::optional<float> intensity,
                      std::optional<Rgb> color) {
  LightChange c;
  c.id = "spot";
  c.position = position;
  c.intensity = intensity;
  c.color = color;
  return LightState{{c}};
}

void BM_DcpMove(benchmark::State& state) {
  auto dcp = make_dcp(static_cast<int>(state.range(0)), state, state.range(1) == 72);
  std::uint64_t rays = 0;
  int i = 0;
  for (auto _ : state) {
    const float x = static_cast<float>(i++ % 6);  // 1 m steps along +X, as in the thesis
    const ilf::DcpResult r = dcp->apply(spot_state(Vec3(x, 5.5f, 0.0f), {}, {}));
    rays += r.rays;
    benchmark::DoNotOptimize(r);
  }
  state.counters["rays_per_move"] = static_cast<double>(rays) / static_cast<double>(i);
}
BENCHMARK(BM_DcpMove)
    ->ArgNames({"upoints", "probes"})
    ->Args({1024, 9})
    ->Args({4096, 9})
    ->Args({8192, 9})
    ->Args({4096, 72})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_DcpIntensityAndColour(benchmark::State& state) {
  auto dcp = make_dcp(4096, state);
  int i = 0;
  for (auto _ : state) {
    const float k = 0.2f + 0.2f * static_cast<float>(i % 5);
    const ilf::DcpResult r =
        dcp->apply(spot_state({}, k, (i++ % 2) ? Rgb(1.0f, 0.5f, 0.2f) : Rgb(1.0f)));
    benchmark::DoNotOptimize(r);
  }
}
BENCHMARK(BM_DcpIntensityAndColour)->Unit(benchmark::kMicrosecond)->UseRealTime();

// Reading the snapshot: entries per second, as a slice or a render would.
void BM_SnapshotEntries(benchmark::State& state) {
  auto dcp = make_dcp(4096, state);
  dcp->apply(spot_state(Vec3(3.0f, 5.5f, 0.0f), {}, {}));
  const ilf::Snapshot snap = dcp->snapshot();
  std::size_t e = 0;
  const std::size_t n = captured().ilf->table.size();
  for (auto _ : state) {
    benchmark::DoNotOptimize(snap.entry(e));
    e = (e + 7919) % n;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SnapshotEntries);

}  // namespace
