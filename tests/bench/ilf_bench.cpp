// ILF lookups per second (one thread, all threads), and build time, memory and file size
// against probe count, on the bundled simple-room, for the 32/32 table (representation 0) and
// the surface atlas (1). Run: build/release/tests/bench/bench_ilf
#include <benchmark/benchmark.h>
#include <sys/resource.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

#include <chrono>
#include <filesystem>

namespace {

using namespace tilf;

struct Room {
  Scene scene = load_scene(TILF_SOURCE_DIR "/deploy/scenes/simple-room/scene.json");
  EmbreeDevice device;
  RenderScene render{device, scene};
  BlackIncidentLight black;
  PathTracer tracer{render, black};

  std::vector<LightProbe> probes(const std::array<int, 3>& grid) const {
    std::vector<LightProbe> out;
    const auto pos = capture::probe_grid(scene.capture_region, grid);
    for (std::size_t i = 0; i < pos.size(); ++i) {
      LightProbe p;
      p.id = static_cast<int>(i);
      p.position = pos[i];
      p.image = capture::render_probe(tracer, pos[i], {64, 32, 16, 1}, i);  // speed only: low spp
      out.push_back(std::move(p));
    }
    return out;
  }
};

const Room& room() {
  static const Room r;
  return r;
}

ilf::BuildOptions options(std::int64_t representation) {
  ilf::BuildOptions o;
  o.representation = representation == 0 ? ilf::Representation::Table : ilf::Representation::Atlas;
  return o;
}

const ilf::Ilf& default_ilf(std::int64_t representation) {
  static const auto probes = room().probes({6, 2, 6});
  static const ilf::Ilf table =
      ilf::build_ilf(probes, room().scene, room().scene.lights, options(0));
  static const ilf::Ilf atlas =
      ilf::build_ilf(probes, room().scene, room().scene.lights, options(1));
  return representation == 0 ? table : atlas;
}

std::vector<Ray> query_rays(std::size_t n) {
  const Bounds3 r = room().scene.capture_region;
  Rng rng(1, 1);
  std::vector<Ray> rays(n);
  for (Ray& ray : rays) {
    ray.origin = r.lo + Vec3(rng.uniform(), rng.uniform(), rng.uniform()) * r.extent();
    const Vec2 u = rng.uniform2();
    const float z = 1 - 2 * u.x, s = std::sqrt(1 - z * z);
    ray.dir = Vec3(s * std::cos(2 * kPi * u.y), z, s * std::sin(2 * kPi * u.y));
  }
  return rays;
}

void BM_IlfLookup(benchmark::State& state) {
  const ilf::Ilf& ilf = default_ilf(state.range(1));
  const int threads = static_cast<int>(state.range(0));
  const tbb::global_control limit(tbb::global_control::max_allowed_parallelism, threads);
  const auto rays = query_rays(1 << 20);
  std::vector<Rgb> out(rays.size());
  for (auto _ : state) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 4096), [&](const auto& r) {
      for (std::size_t i = r.begin(); i < r.end(); ++i)
        out[i] = ilf.radiance(rays[i]);
    });
    benchmark::DoNotOptimize(out.data());
  }
  state.counters["Mlookups/s"] = benchmark::Counter(double(rays.size()) * state.iterations() * 1e-6,
                                                    benchmark::Counter::kIsRate);
}
BENCHMARK(BM_IlfLookup)
    ->ArgsProduct({{1, 2}, {0, 1}})
    ->ArgNames({"threads", "atlas"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

void BM_IlfBuild(benchmark::State& state) {
  const int n = static_cast<int>(state.range(0));
  const auto probes = room().probes({n, 2, n});
  ilf::BuildReport report;
  std::size_t file_bytes = 0, memory = 0;
  for (auto _ : state) {
    const ilf::Ilf ilf =
        ilf::build_ilf(probes, room().scene, room().scene.lights, options(state.range(1)), &report);
    memory = ilf.memory_bytes();
    const auto path = std::filesystem::temp_directory_path() / "bench_ilf.tilf";
    ilf::save_ilf(path, ilf);
    file_bytes = std::filesystem::file_size(path);
    std::filesystem::remove(path);
  }
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  state.counters["probes"] = static_cast<double>(probes.size());
  state.counters["build_s"] = report.seconds;
  state.counters["file_MiB"] = file_bytes / 1048576.0;
  state.counters["memory_MiB"] = memory / 1048576.0;
  state.counters["peak_rss_MiB"] = usage.ru_maxrss / 1024.0;
}
BENCHMARK(BM_IlfBuild)
    ->ArgsProduct({{2, 4, 6, 8}, {0, 1}})
    ->ArgNames({"grid", "atlas"})
    ->Unit(benchmark::kSecond)
    ->UseRealTime()
    ->Iterations(1);

}  // namespace
