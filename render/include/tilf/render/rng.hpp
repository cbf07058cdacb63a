#pragma once
// PCG32 (O'Neill): small, fast, statistically sound. Every random choice in tilf takes its
// stream from (seed, purpose, index), so results never depend on thread scheduling.
#include <tilf/render/math.hpp>

#include <cstdint>
#include <utility>

namespace tilf {

class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t stream) : state_(0), inc_((stream << 1u) | 1u) {
    next_u32();
    state_ += mix(seed);
    next_u32();
  }

  // Forced inline (as the two below): the path tracer's bounce is a large function, in which
  // GCC would otherwise call these few instructions out of line.
  [[gnu::always_inline]] std::uint32_t next_u32() {
    const std::uint64_t old = state_;
    state_ = old * kMultiplier + inc_;
    const auto xorshifted = static_cast<std::uint32_t>(((old >> 18u) ^ old) >> 27u);
    const auto rot = static_cast<std::uint32_t>(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }

  // Uniform in [0, 1): 24 random bits, so 1.0f is never returned.
  [[gnu::always_inline]] float uniform() { return static_cast<float>(next_u32() >> 8) * 0x1p-24f; }
  [[gnu::always_inline]] Vec2 uniform2() {
    const float a = uniform();
    return {a, uniform()};
  }

  // Moves on as N draws would, without computing them: one step of the generator's jump-ahead
  // (the LCG applied N times is state · a^N + inc · (1 + a + … + a^(N−1))).
  template <unsigned N>
  void skip() {
    constexpr auto jump = [] {
      std::uint64_t mul = 1, add = 0;
      for (unsigned i = 0; i < N; ++i) {
        add = add * kMultiplier + 1;
        mul *= kMultiplier;
      }
      return std::pair{mul, add};
    }();
    state_ = state_ * jump.first + inc_ * jump.second;
  }

  // SplitMix64 finaliser, used to derive well-spread seeds from (seed, index) pairs.
  static std::uint64_t mix(std::uint64_t x) {
    x += 0x9E3779B97F4A7C15ULL;
    x = (x ^ (x >> 30u)) * 0xBF58476D1CE4E5B9ULL;
    x = (x ^ (x >> 27u)) * 0x94D049BB133111EBULL;
    return x ^ (x >> 31u);
  }

 private:
  static constexpr std::uint64_t kMultiplier = 6364136223846793005ULL;
  std::uint64_t state_;
  std::uint64_t inc_;
};

}  // namespace tilf
