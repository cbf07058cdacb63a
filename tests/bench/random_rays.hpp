#pragma once
// The plain Embree microbenchmark that the renderer benchmarks print beside their own ray
// rates (DESIGN.md §8): incoherent closest-hit rays from random points in a box, in random
// directions, through Embree's stream API on all threads.
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>
#include <tilf/render/embree.hpp>

#include <chrono>
#include <random>
#include <span>
#include <vector>

namespace tilf::bench {

inline double embree_random_rays_per_second(const RayScene& rays, const Bounds3& box) {
  const std::size_t n = 1 << 21;
  std::vector<Ray> batch(n);
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (auto& r : batch) {
    r.origin = box.lo + Vec3(u(rng), u(rng), u(rng)) * box.extent();
    const float z = 1.0f - 2.0f * u(rng), phi = 2.0f * kPi * u(rng), s = std::sqrt(1.0f - z * z);
    r.dir = Vec3(s * std::cos(phi), z, s * std::sin(phi));
  }
  std::vector<Hit> hits(n);
  const auto t0 = std::chrono::steady_clock::now();
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 4096), [&](const auto& r) {
    rays.intersect(std::span(batch).subspan(r.begin(), r.size()),
                   std::span(hits).subspan(r.begin(), r.size()));
  });
  return n / std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace tilf::bench
