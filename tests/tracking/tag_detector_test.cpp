#include <gtest/gtest.h>
#include <tilf/tracking/tag_detector.hpp>

#include <vector>

namespace tilf::tracking {
namespace {

// Draws the family's bitmap for id at (x0, y0), each cell scale × scale pixels, on a grey page.
struct Page {
  int width = 640, height = 480;
  std::vector<std::uint8_t> pixels = std::vector<std::uint8_t>(640 * 480, 128);
  GrayView view() const { return {width, height, width, pixels.data()}; }
};

void draw(Page& page, const TagDetector::Cells& cells, int x0, int y0, int scale) {
  for (int cy = 0; cy < cells.side; ++cy) {
    for (int cx = 0; cx < cells.side; ++cx) {
      const auto v = cells.values[cy * cells.side + cx];
      for (int y = 0; y < scale; ++y) {
        for (int x = 0; x < scale; ++x)
          page.pixels[(y0 + cy * scale + y) * page.width + x0 + cx * scale + x] = v;
      }
    }
  }
}

TEST(TagDetector, DetectsRenderedTagWithIdAndCorners) {
  const TagDetector detector;
  ASSERT_EQ(detector.family_size(), 587);
  const auto cells = detector.tag_cells(42);
  ASSERT_EQ(cells.side, 10);  // 6x6 data + black border + white border
  Page page;
  const int scale = 16, x0 = 100, y0 = 80;
  draw(page, cells, x0, y0, scale);
  const auto found = detector.detect(page.view());
  ASSERT_EQ(found.size(), 1u);
  EXPECT_EQ(found[0].id, 42);
  EXPECT_EQ(found[0].hamming, 0);
  // The black square spans cells 1..8, i.e. pixels [x0 + 16, x0 + 144).
  const float lo_x = x0 + scale, hi_x = x0 + 9 * scale, lo_y = y0 + scale, hi_y = y0 + 9 * scale;
  EXPECT_NEAR(found[0].center.x, (lo_x + hi_x) / 2, 1.0f);
  EXPECT_NEAR(found[0].center.y, (lo_y + hi_y) / 2, 1.0f);
  for (const auto& c : found[0].corners) {
    const bool on_x = std::abs(c.x - lo_x) < 1.5f || std::abs(c.x - hi_x) < 1.5f;
    const bool on_y = std::abs(c.y - lo_y) < 1.5f || std::abs(c.y - hi_y) < 1.5f;
    EXPECT_TRUE(on_x && on_y) << c.x << "," << c.y;
  }
}

TEST(TagDetector, BlankImageHasNoDetections) {
  const TagDetector detector;
  const Page page;
  EXPECT_TRUE(detector.detect(page.view()).empty());
}

TEST(TagDetector, BadFamilyAndIdAreErrors) {
  EXPECT_THROW(TagDetector({.family = "tag99h99"}), std::invalid_argument);
  const TagDetector detector;
  EXPECT_THROW(detector.tag_cells(587), std::out_of_range);
  EXPECT_THROW(detector.detect(GrayView{}), std::invalid_argument);
}

}  // namespace
}  // namespace tilf::tracking
