// Path tracer speed on the bundled simple-room, beside a plain Embree microbenchmark of random
// rays on the same scene in the same run (DESIGN.md §8). Run:
// build/release/tests/bench/bench_render
#include <benchmark/benchmark.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/renderer.hpp>
#include <tilf/render/scene_loader.hpp>

#include <chrono>

#include "cpu_time.hpp"
#include "random_rays.hpp"

namespace {

using namespace tilf;

struct Room {
  EmbreeDevice device;
  RenderScene scene;
  BlackIncidentLight black;
  PathTracer tracer;
  Room()
      : scene(device, load_scene(TILF_SOURCE_DIR "/deploy/scenes/simple-room/scene.json")),
        tracer(scene, black) {}
};

Room& room() {
  static Room r;  // built once: BVH construction is not what these benchmarks measure
  return r;
}

void BM_PathTracerVsEmbree(benchmark::State& state) {
  Room& r = room();
  const Camera cam = r.scene.scene().cameras.at("main");
  RenderSettings s;
  s.width = 320;
  s.height = 180;
  RayCounts counts;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(render_image(r.tracer, cam, s, 4, &counts));
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  Bounds3 inner = r.scene.scene().bounds();
  inner.lo += Vec3(0.01f);
  inner.hi -= Vec3(0.01f);
  const double embree = bench::embree_random_rays_per_second(r.scene.rays(), inner);
  const double traced = double(counts.closest + counts.occlusion) / seconds;
  state.counters["pt_Mrays/s"] = traced * 1e-6;
  state.counters["embree_Mrays/s"] = embree * 1e-6;
  state.counters["ratio"] = traced / embree;
}
BENCHMARK(BM_PathTracerVsEmbree)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);

// Frame 640×360 from the main camera at 1 and 16 spp.
void BM_Frame640x360(benchmark::State& state) {
  Room& r = room();
  const Camera cam = r.scene.scene().cameras.at("main");
  RenderSettings s;
  s.width = 640;
  s.height = 360;
  const int spp = static_cast<int>(state.range(0));
  double cpu = 0.0;
  for (auto _ : state) {
    const double c0 = bench::process_cpu_seconds();
    benchmark::DoNotOptimize(render_image(r.tracer, cam, s, spp));
    cpu += bench::process_cpu_seconds() - c0;
  }
  // The process's CPU time per frame: half of it is the frame's time on two idle cores.
  state.counters["cpu_ms/frame"] = 1e3 * cpu / static_cast<double>(state.iterations());
}
BENCHMARK(BM_Frame640x360)->Arg(1)->Arg(16)->Unit(benchmark::kMillisecond)->UseRealTime();

// One 128×64 probe at 256 spp at the capture region's centre.
void BM_Probe128x64(benchmark::State& state) {
  Room& r = room();
  const Bounds3 region = r.scene.scene().capture_region;
  const capture::ProbeSettings p{128, 64, 256, 1};
  for (auto _ : state)
    benchmark::DoNotOptimize(capture::render_probe(r.tracer, 0.5f * (region.lo + region.hi), p));
}
BENCHMARK(BM_Probe128x64)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(2);

}  // namespace
