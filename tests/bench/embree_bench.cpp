// Embree microbenchmark: incoherent closest-hit and occlusion rays inside a closed box room.
// The path tracer's rays/s are compared against these figures (DESIGN.md §8).
#include <benchmark/benchmark.h>
#include <tbb/parallel_for.h>
#include <tilf/render/embree.hpp>

#include <random>
#include <vector>

namespace {

using namespace tilf;

// A 14 x 6 x 14 m box of 12 triangles, as the simple room's shell.
RayScene box_room(const EmbreeDevice& device) {
  RayScene scene(device);
  const Vec3 lo(-7, 0, -7), hi(7, 6, 7);
  std::vector<Vec3> v;
  for (int k = 0; k < 8; ++k)
    v.emplace_back(k & 1 ? hi.x : lo.x, k & 2 ? hi.y : lo.y, k & 4 ? hi.z : lo.z);
  const std::vector<glm::uvec3> idx{{0, 1, 3}, {0, 3, 2}, {4, 6, 7}, {4, 7, 5},
                                    {0, 4, 5}, {0, 5, 1}, {2, 3, 7}, {2, 7, 6},
                                    {0, 2, 6}, {0, 6, 4}, {1, 5, 7}, {1, 7, 3}};
  scene.add_triangles(v, idx);
  scene.commit();
  return scene;
}

std::vector<Ray> random_rays(std::size_t n) {
  std::mt19937 rng(1);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  std::vector<Ray> rays(n);
  for (auto& r : rays) {
    r.origin = Vec3(5.0f * u(rng), 3.0f + 2.0f * u(rng), 5.0f * u(rng));
    Vec3 d;
    do
      d = Vec3(u(rng), u(rng), u(rng));
    while (glm::dot(d, d) > 1.0f || glm::dot(d, d) < 1e-4f);
    r.dir = glm::normalize(d);
  }
  return rays;
}

void BM_EmbreeClosestHit(benchmark::State& state) {
  const EmbreeDevice device;
  const RayScene scene = box_room(device);
  const auto rays = random_rays(1 << 20);
  std::vector<Hit> hits(rays.size());
  for (auto _ : state) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 4096), [&](const auto& r) {
      scene.intersect(std::span(rays).subspan(r.begin(), r.size()),
                      std::span(hits).subspan(r.begin(), r.size()));
    });
    benchmark::DoNotOptimize(hits.data());
  }
  state.counters["rays/s"] =
      benchmark::Counter(double(rays.size()) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EmbreeClosestHit)->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_EmbreeOcclusion(benchmark::State& state) {
  const EmbreeDevice device;
  const RayScene scene = box_room(device);
  auto rays = random_rays(1 << 20);
  for (auto& r : rays)
    r.tfar = 4.0f;
  std::vector<std::uint8_t> blocked(rays.size());
  for (auto _ : state) {
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, rays.size(), 4096), [&](const auto& r) {
      scene.occluded(std::span(rays).subspan(r.begin(), r.size()),
                     std::span(blocked).subspan(r.begin(), r.size()));
    });
    benchmark::DoNotOptimize(blocked.data());
  }
  state.counters["rays/s"] =
      benchmark::Counter(double(rays.size()) * state.iterations(), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EmbreeOcclusion)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
