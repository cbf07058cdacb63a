#include <gtest/gtest.h>
#include <tilf/tracking/brightness.hpp>

#include <cmath>
#include <vector>

namespace tilf::tracking {
namespace {

TEST(Brightness, DiscMeanThroughTheExposureModel) {
  std::vector<std::uint8_t> px(64 * 48, 10);
  for (int y = 20; y < 29; ++y) {
    for (int x = 30; x < 39; ++x)
      px[y * 64 + x] = 100;
  }
  const GrayView img{64, 48, 64, px.data()};
  const ExposureModel linear{2.0, 1.0};
  const auto m = measure_disc(img, {34.0, 24.0}, 3.5, linear);
  EXPECT_GT(m.pixels, 30);
  EXPECT_EQ(m.saturated, 0);
  EXPECT_NEAR(m.radiance, 100.0 / 255.0 / 2.0, 1e-9);  // exposure divides out
  // Twice the exposure, same scene radiance: the same measure.
  std::vector<std::uint8_t> px2 = px;
  for (auto& v : px2)
    v = static_cast<std::uint8_t>(std::min(255, 2 * v));
  const auto m2 = measure_disc(GrayView{64, 48, 64, px2.data()}, {34.0, 24.0}, 3.5, {4.0, 1.0});
  EXPECT_NEAR(m2.radiance, m.radiance, 1e-9);
  // Gamma 2.2: the pixel is linearised first.
  EXPECT_NEAR(ExposureModel({1.0, 2.2}).radiance(128), std::pow(128.0 / 255.0, 2.2), 1e-12);
  // Partly outside the image: only pixels inside count; saturated ones are counted.
  px[0] = 255;
  const auto edge = measure_disc(img, {0.0, 0.0}, 1.5, linear);
  EXPECT_EQ(edge.pixels, 4);
  EXPECT_EQ(edge.saturated, 1);
}

}  // namespace
}  // namespace tilf::tracking
