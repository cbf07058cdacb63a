#include <gtest/gtest.h>
#include <tilf/capture/pixel_convert.hpp>

#include <opencv2/imgcodecs.hpp>

#include <array>
#include <cstdint>
#include <cstdlib>
#include <stdexcept>
#include <vector>

namespace tilf::capture {
namespace {

using Bytes = std::vector<std::uint8_t>;

RawImage raw(RawPixelFormat f, int w, int h, const Bytes& plane0, std::size_t stride0) {
  RawImage r;
  r.format = f;
  r.width = w;
  r.height = h;
  r.plane0 = plane0;
  r.stride0 = stride0;
  return r;
}

void expect_bgr_near(const Bytes& px, std::size_t i, std::array<int, 3> bgr, int tol = 1) {
  for (int c = 0; c < 3; ++c)
    EXPECT_LE(std::abs(px[i * 3 + c] - bgr[c]), tol)
        << "pixel " << i << " channel " << c << ": " << int(px[i * 3 + c]) << " vs " << bgr[c];
}

// BT.601 limited-range reference colours (Y, U, V) -> B, G, R.
TEST(PixelConvert, YuyvToBgrKnownColours) {
  const struct {
    std::uint8_t y, u, v;
    std::array<int, 3> bgr;
  } colours[] = {
      {16, 128, 128, {0, 0, 0}},         // black
      {235, 128, 128, {255, 255, 255}},  // white
      {126, 128, 128, {128, 128, 128}},  // mid grey
      {81, 90, 240, {0, 0, 255}},        // red
      {145, 54, 34, {0, 255, 0}},        // green
      {41, 240, 110, {255, 0, 0}},       // blue
  };
  for (const auto& c : colours) {
    const Bytes yuyv = {c.y, c.u, c.y, c.v};
    const Bytes bgr = convert_pixels(raw(RawPixelFormat::Yuyv, 2, 1, yuyv, 4), PixelFormat::Bgr8);
    ASSERT_EQ(bgr.size(), 6u);
    expect_bgr_near(bgr, 0, c.bgr);
    expect_bgr_near(bgr, 1, c.bgr);
  }
}

TEST(PixelConvert, YuyvPairsShareChromaAndRowPaddingIsSkipped) {
  // 2x2, stride 8: four padding bytes per row that must not leak into the image.
  const Bytes yuyv = {16,  128, 235, 128, 0xEE, 0xEE, 0xEE, 0xEE,
                      235, 128, 16,  128, 0xEE, 0xEE, 0xEE, 0xEE};
  const Bytes bgr = convert_pixels(raw(RawPixelFormat::Yuyv, 2, 2, yuyv, 8), PixelFormat::Bgr8);
  ASSERT_EQ(bgr.size(), 12u);
  expect_bgr_near(bgr, 0, {0, 0, 0}, 0);
  expect_bgr_near(bgr, 1, {255, 255, 255}, 0);
  expect_bgr_near(bgr, 2, {255, 255, 255}, 0);
  expect_bgr_near(bgr, 3, {0, 0, 0}, 0);
  // Gray is the raw luma, untouched.
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Yuyv, 2, 2, yuyv, 8), PixelFormat::Gray8),
            (Bytes{16, 235, 235, 16}));
}

TEST(PixelConvert, GreyPassesThroughAndReplicatesToBgr) {
  const Bytes grey = {1, 2, 3, 99, 4, 5, 6, 99};  // 3x2, stride 4
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Gray8, 3, 2, grey, 4), PixelFormat::Gray8),
            (Bytes{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Gray8, 1, 1, grey, 4), PixelFormat::Bgr8),
            (Bytes{1, 1, 1}));
}

TEST(PixelConvert, PackedRgbChannelOrders) {
  const Bytes px = {10, 20, 30, 40};
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Bgr24, 1, 1, px, 3), PixelFormat::Bgr8),
            (Bytes{10, 20, 30}));
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Rgb24, 1, 1, px, 3), PixelFormat::Bgr8),
            (Bytes{30, 20, 10}));
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Bgrx32, 1, 1, px, 4), PixelFormat::Bgr8),
            (Bytes{10, 20, 30}));
  EXPECT_EQ(convert_pixels(raw(RawPixelFormat::Rgbx32, 1, 1, px, 4), PixelFormat::Bgr8),
            (Bytes{30, 20, 10}));
  // BT.601 luma of pure channels: 0.114 B, 0.587 G, 0.299 R.
  EXPECT_EQ(
      convert_pixels(raw(RawPixelFormat::Bgr24, 1, 1, Bytes{255, 0, 0}, 3), PixelFormat::Gray8),
      (Bytes{29}));
  EXPECT_EQ(
      convert_pixels(raw(RawPixelFormat::Bgr24, 1, 1, Bytes{0, 255, 0}, 3), PixelFormat::Gray8),
      (Bytes{150}));
  EXPECT_EQ(
      convert_pixels(raw(RawPixelFormat::Bgr24, 1, 1, Bytes{77, 77, 77}, 3), PixelFormat::Gray8),
      (Bytes{77}));
}

TEST(PixelConvert, Nv12UsesTheHalfResolutionChromaPlane) {
  const Bytes y = {81, 81, 16, 235};  // 2x2: two red-luma pixels, then black and white
  const Bytes uv = {90, 240};         // one chroma sample for the 2x2 block: red
  RawImage r = raw(RawPixelFormat::Nv12, 2, 2, y, 2);
  r.plane1 = uv;
  r.stride1 = 2;
  const Bytes bgr = convert_pixels(r, PixelFormat::Bgr8);
  expect_bgr_near(bgr, 0, {0, 0, 255});
  expect_bgr_near(bgr, 1, {0, 0, 255});
  EXPECT_EQ(convert_pixels(r, PixelFormat::Gray8), y);
}

TEST(PixelConvert, ShortBuffersAreRejected) {
  const Bytes small(7);
  EXPECT_THROW(convert_pixels(raw(RawPixelFormat::Yuyv, 2, 2, small, 4), PixelFormat::Bgr8),
               std::invalid_argument);
  EXPECT_THROW(convert_pixels(raw(RawPixelFormat::Yuyv, 4, 1, small, 4), PixelFormat::Bgr8),
               std::invalid_argument);  // stride below the row size
  EXPECT_THROW(convert_pixels(raw(RawPixelFormat::Gray8, 0, 1, small, 4), PixelFormat::Gray8),
               std::invalid_argument);
  RawImage nv = raw(RawPixelFormat::Nv12, 2, 2, Bytes(4), 2);  // no chroma plane
  EXPECT_THROW(convert_pixels(nv, PixelFormat::Bgr8), std::invalid_argument);
}

TEST(PixelConvert, MjpegDecodes) {
  // Flat colour blocks survive JPEG at quality 100 within a few levels.
  cv::Mat img(16, 32, CV_8UC3, cv::Scalar(200, 40, 10));
  img(cv::Rect(16, 0, 16, 16)).setTo(cv::Scalar(10, 220, 90));
  std::vector<std::uint8_t> jpeg;
  ASSERT_TRUE(cv::imencode(".jpg", img, jpeg, {cv::IMWRITE_JPEG_QUALITY, 100}));
  const DecodedImage d = decode_jpeg(jpeg, PixelFormat::Bgr8);
  ASSERT_EQ(d.width, 32);
  ASSERT_EQ(d.height, 16);
  expect_bgr_near(d.pixels, 8 * 32 + 4, {200, 40, 10}, 4);
  expect_bgr_near(d.pixels, 8 * 32 + 28, {10, 220, 90}, 4);
  EXPECT_EQ(decode_jpeg(jpeg, PixelFormat::Gray8).pixels.size(), 32u * 16u);

  const Bytes garbage = {0xFF, 0xD8, 1, 2, 3, 4, 5};
  EXPECT_THROW(decode_jpeg(garbage, PixelFormat::Bgr8), std::invalid_argument);
  EXPECT_THROW(decode_jpeg({}, PixelFormat::Bgr8), std::invalid_argument);
}

}  // namespace
}  // namespace tilf::capture
