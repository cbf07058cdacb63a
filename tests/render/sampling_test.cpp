// The trig-free warps against libm, and max_component's NaN rule.
#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include <tilf/render/rng.hpp>
#include <tilf/render/sampling.hpp>

namespace tilf {
namespace {

TEST(Sampling, CosSinQuarterMatchesLibmToFloatRounding) {
  Rng rng(3, 7);
  double worst = 0.0;
  for (int i = 0; i < 100000; ++i) {
    const float x = (kPi / 4.0f) * (2.0f * rng.uniform() - 1.0f);
    const Vec2 cs = cos_sin_quarter(x);
    worst = std::max(
        {worst, std::abs(cs.x - std::cos(double(x))), std::abs(cs.y - std::sin(double(x)))});
  }
  EXPECT_LT(worst, 1.2e-7);  // one float ulp at 1
}

TEST(Sampling, ConcentricDiskIsShirleyChiusMap) {
  Rng rng(4, 2);
  for (int i = 0; i < 100000; ++i) {
    const Vec2 u = rng.uniform2();
    const Vec2 o = 2.0f * u - Vec2(1.0f);
    const bool x_major = std::abs(o.x) > std::abs(o.y);
    const double r = x_major ? o.x : o.y;
    const double theta =
        x_major ? kPi / 4.0 * (double(o.y) / o.x) : kPi / 2.0 - kPi / 4.0 * (double(o.x) / o.y);
    const Vec2 d = sample_uniform_disk(u);
    ASSERT_NEAR(d.x, r * std::cos(theta), 3e-7) << u.x << " " << u.y;
    ASSERT_NEAR(d.y, r * std::sin(theta), 3e-7) << u.x << " " << u.y;
  }
  EXPECT_EQ(sample_uniform_disk(Vec2(0.5f)), Vec2(0.0f));
}

TEST(Sampling, MaxComponentIgnoresNanAsFmax) {
  EXPECT_EQ(max_component(Vec3(1.0f, NAN, 0.5f)), 1.0f);
  EXPECT_EQ(max_component(Vec3(NAN, NAN, -2.0f)), -2.0f);
  EXPECT_EQ(max_component(Vec3(-1.0f, 3.0f, 2.0f)), 3.0f);
  EXPECT_TRUE(std::isnan(max_component(Vec3(NAN))));
  EXPECT_EQ(max_component(Vec3(0.0f, INFINITY, NAN)), INFINITY);
}

TEST(Rng, SkipMovesOnAsTheDrawsWould) {
  for (std::uint64_t stream = 0; stream < 4; ++stream) {
    Rng drawn(11, stream), skipped(11, stream);
    drawn.uniform();
    skipped.skip<1>();
    EXPECT_EQ(drawn.next_u32(), skipped.next_u32());
    drawn.uniform2();
    skipped.skip<2>();
    EXPECT_EQ(drawn.next_u32(), skipped.next_u32());
    for (int i = 0; i < 5; ++i)
      drawn.next_u32();
    skipped.skip<5>();
    EXPECT_EQ(drawn.next_u32(), skipped.next_u32());
  }
}

TEST(Sampling, IsFiniteFailsNanAndInfInAnyComponent) {
  const float lowest = std::numeric_limits<float>::denorm_min();
  const float big = std::numeric_limits<float>::max();
  EXPECT_TRUE(is_finite(Vec3(0.0f, -0.0f, lowest)));
  EXPECT_TRUE(is_finite(Vec3(big, -big, big)));  // x − x stays 0 where x + x would overflow
  for (int axis = 0; axis < 3; ++axis) {
    for (const float bad : {NAN, INFINITY, -INFINITY}) {
      Vec3 v(1.0f);
      v[axis] = bad;
      EXPECT_FALSE(is_finite(v)) << axis << " " << bad;
    }
  }
  EXPECT_FALSE(is_finite(Vec3(INFINITY, -INFINITY, 0.0f)));
}

}  // namespace
}  // namespace tilf
