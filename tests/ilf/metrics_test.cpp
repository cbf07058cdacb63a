#include <gtest/gtest.h>
#include <tilf/ilf/metrics.hpp>

#include <cmath>

#include <vector>

namespace tilf::ilf {
namespace {

TEST(Metrics, IdenticalInputsHaveZeroError) {
  const std::vector<Rgb> a{Rgb(1, 2, 3), Rgb(0.5f), Rgb(4, 0, 1)};
  const ErrorMetrics m = compare(a, a);
  EXPECT_EQ(m.count, 3u);
  EXPECT_EQ(m.nrmse_luma, 0.0f);
  EXPECT_EQ(m.mape, 0.0f);
  EXPECT_EQ(m.rmse_max, 0.0f);
}

TEST(Metrics, KnownValues) {
  // Grey values, so luminance equals the value: gt = {1, 3}, pred = {2, 3}.
  const std::vector<Rgb> gt{Rgb(1.0f), Rgb(3.0f)};
  const std::vector<Rgb> pred{Rgb(2.0f), Rgb(3.0f)};
  const ErrorMetrics m = compare(pred, gt);
  const float rmse = std::sqrt(0.5f);  // sqrt((1 + 0) / 2)
  EXPECT_NEAR(m.nrmse_luma, rmse / 2.0f, 1e-6f);
  EXPECT_NEAR(m.nrmse.g, rmse / 2.0f, 1e-6f);
  EXPECT_NEAR(m.rmse_max, rmse / 3.0f, 1e-6f);
  EXPECT_NEAR(m.mape, 50.0f, 1e-4f);  // (1/1 + 0/3) / 2
}

TEST(Metrics, MapeFloorKeepsDarkSamplesFinite) {
  const std::vector<Rgb> gt{Rgb(0.0f), Rgb(100.0f)};
  const std::vector<Rgb> pred{Rgb(0.5f), Rgb(100.0f)};
  const ErrorMetrics m = compare(pred, gt);
  // floor = 0.01 * mean(gt) = 0.5, so the dark sample's error is 0.5 / 0.5 = 100 %.
  EXPECT_NEAR(m.mape, 50.0f, 1e-3f);
}

TEST(Metrics, NonFiniteSamplesAreSkippedAndEmptyIsZero) {
  const std::vector<Rgb> gt{Rgb(1.0f), Rgb(NAN), Rgb(1.0f)};
  const std::vector<Rgb> pred{Rgb(1.0f), Rgb(1.0f), Rgb(INFINITY)};
  const ErrorMetrics m = compare(pred, gt);
  EXPECT_EQ(m.count, 1u);
  EXPECT_EQ(m.nrmse_luma, 0.0f);
  const ErrorMetrics empty = compare({}, {});
  EXPECT_EQ(empty.count, 0u);
  const std::vector<Rgb> zeros(4, Rgb(0.0f));
  const ErrorMetrics z = compare(zeros, zeros);
  EXPECT_FALSE(std::isnan(z.nrmse_luma));
  EXPECT_FALSE(std::isnan(z.mape));
}

// walls_only judges measured walls: entries that see a light, or that the capture filled in
// over a lamp, in either table, are left out.
TEST(Metrics, WallsOnlyLeavesOutLightsAndFilledInEntries) {
  Bounds3 region;
  region.lo = Vec3(0.0f);
  region.hi = Vec3(1.0f);
  Ilf truth;
  truth.layout = Layout::make(region, 1, 2);
  ASSERT_GE(truth.layout.entry_count, 4u);
  truth.table.assign(truth.layout.entry_count, Rgb(1.0f));
  truth.hits.assign(truth.layout.entry_count, HitRecord{1.0f, 0, -1, HitKind::Wall, 0});
  Ilf pred = truth;
  pred.table[0] = Rgb(5.0f), truth.hits[0].flags = kHitFilled;  // filled in the truth
  pred.table[1] = Rgb(7.0f), pred.hits[1].flags = kHitFilled;   // filled in the prediction
  pred.table[2] = Rgb(9.0f), truth.hits[2].kind = HitKind::Light;
  pred.table[3] = Rgb(2.0f);  // a measured wall in both: judged
  const ErrorMetrics walls = compare(pred, truth, true);
  EXPECT_EQ(walls.count, truth.layout.entry_count - 3);
  EXPECT_NEAR(walls.rmse_max, std::sqrt(1.0f / static_cast<float>(walls.count)), 1e-6f);
  EXPECT_EQ(compare(pred, truth, false).count, truth.layout.entry_count);
}

TEST(Metrics, SizeMismatchIsAnError) {
  const std::vector<Rgb> a(2), b(3);
  EXPECT_THROW(compare(a, b), std::invalid_argument);
}

}  // namespace
}  // namespace tilf::ilf
