// Synthetic objects lit by the ILF (docs/rendering.md): ms per 640×360 frame at 1 and 16 spp
// for each bundled objects set, lit by the capture itself and by a DCP snapshot after a light
// move, with the renderer's rays/s beside a plain Embree random-ray microbenchmark on the same
// room in the same run (DESIGN.md §8). Run: build/release/tests/bench/bench_render_ilf
#include <benchmark/benchmark.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/renderer.hpp>

#include <chrono>
#include <cstdio>
#include <map>
#include <memory>

#include "cpu_time.hpp"
#include "random_rays.hpp"

namespace {

using namespace tilf;

// One room captured once (a small probe grid: the table's size, not its quality, is what
// costs at render time, so the build uses the default 32 × 32 resolutions of `tilf ilf build`),
// with its objects lit by the capture and by a snapshot after the first light moved 1 m.
struct Lit {
  EmbreeDevice device;
  Scene room;
  ObjectSet objects;
  std::shared_ptr<const ilf::Ilf> capture;
  std::unique_ptr<ilf::Dcp> dcp;
  std::unique_ptr<ilf::IlfObjectRenderer> by_capture, by_snapshot;
  // The same scene under a constant incident light: the renderer's own cost, without lookups.
  struct Grey final : IncidentLight {
    Rgb radiance(const Ray&) const override { return Rgb(0.1f); }
  } grey;
  std::unique_ptr<ObjectRenderer> by_grey;
  double embree_rays_per_second = 0.0;

  explicit Lit(const std::string& name)
      : room(load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/" + name + "/scene.json")),
        objects(load_objects(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/" + name +
                             "/objects.json")) {
    const auto t0 = std::chrono::steady_clock::now();
    const BlackIncidentLight black;
    const RenderScene render(device, room);
    const PathTracer tracer(render, black);
    const auto probes = capture::render_probes(
        tracer, capture::probe_grid(room.capture_region, {4, 2, 4}), {64, 32, 16, 1});
    capture = std::make_shared<const ilf::Ilf>(
        ilf::build_ilf(probes, room, room.lights, ilf::BuildOptions{}));
    dcp = std::make_unique<ilf::Dcp>(capture, room, current_light_state(room));
    LightChange move;
    move.id = room.lights.front().id;
    move.position = room.lights.front().position + Vec3(1.0f, 0.0f, 0.0f);
    dcp->apply(LightState{{move}});
    by_capture = std::make_unique<ilf::IlfObjectRenderer>(device, room, objects, capture);
    by_snapshot = std::make_unique<ilf::IlfObjectRenderer>(device, room, objects, dcp->snapshot());
    by_grey = std::make_unique<ObjectRenderer>(device, room, objects, room.lights, grey,
                                               room.capture_region);
    Bounds3 inner = room.bounds();
    inner.lo += Vec3(0.01f);
    inner.hi -= Vec3(0.01f);
    embree_rays_per_second = bench::embree_random_rays_per_second(render.rays(), inner);
    std::fprintf(stderr, "%s: set up (capture, ILF %zu entries, DCP) in %.1f s\n", name.c_str(),
                 capture->layout.entry_count,
                 std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
};

Lit& lit(const std::string& name) {
  static std::map<std::string, std::unique_ptr<Lit>> rooms;  // built once per process
  auto& r = rooms[name];
  if (!r) r = std::make_unique<Lit>(name);
  return *r;
}

// Arguments: room (0 simple-room, 1 studio), light (0 capture, 1 snapshot, 2 constant), spp.
void BM_IlfFrame640x360(benchmark::State& state) {
  const std::string name = state.range(0) == 0 ? "simple-room" : "studio";
  Lit& l = lit(name);
  const RadianceEstimator& r = state.range(1) == 0 ? l.by_capture->renderer()
                               : state.range(1) == 1
                                   ? l.by_snapshot->renderer()
                                   : static_cast<const RadianceEstimator&>(*l.by_grey);
  const int spp = static_cast<int>(state.range(2));
  const Camera cam = l.room.cameras.at("main");
  RenderSettings s;
  s.width = 640;
  s.height = 360;
  RayCounts counts;
  double seconds = 0.0, cpu = 0.0;
  for (auto _ : state) {
    const auto t0 = std::chrono::steady_clock::now();
    const double c0 = bench::process_cpu_seconds();
    benchmark::DoNotOptimize(render_image(r, cam, s, spp, &counts));
    cpu += bench::process_cpu_seconds() - c0;
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  }
  state.counters["cpu_ms/frame"] = 1e3 * cpu / static_cast<double>(state.iterations());
  const double traced = double(counts.closest + counts.occlusion) / seconds;
  state.counters["Mrays/s"] = traced * 1e-6;
  state.counters["embree_Mrays/s"] = l.embree_rays_per_second * 1e-6;
  state.counters["ratio"] = traced / l.embree_rays_per_second;
  state.SetLabel(name + (state.range(1) == 0   ? " capture"
                         : state.range(1) == 1 ? " snapshot"
                                               : " constant"));
}
BENCHMARK(BM_IlfFrame640x360)
    ->ArgsProduct({{0, 1}, {0, 1, 2}, {1, 16}})
    ->ArgNames({"room", "light", "spp"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
