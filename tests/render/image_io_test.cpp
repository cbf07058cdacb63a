#include <gtest/gtest.h>

#include <tilf/render/image_io.hpp>
#include "test_support.hpp"

#include <algorithm>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <random>

namespace tilf {
namespace {

using test::temp_path;

TEST(ImageIo, ExrFloatRoundTripIsBitExact) {
  Image image(37, 19);
  std::mt19937 rng(7);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  for (auto& p : image.pixels)
    p = Rgb(u(rng) * 1e4f, u(rng) * 1e-6f, u(rng));
  image.at(3, 4) = Rgb(0.0f, 65504.0f * 3.0f, 1.0f / 3.0f);  // beyond half range
  const auto path = temp_path("roundtrip.exr");
  write_exr(path, image);
  const Image back = read_exr(path);
  ASSERT_EQ(back.width, image.width);
  ASSERT_EQ(back.height, image.height);
  EXPECT_EQ(std::memcmp(back.pixels.data(), image.pixels.data(), image.size() * sizeof(Rgb)), 0);
}

TEST(ImageIo, MultichannelExrRoundTripsEveryChannelBitExact) {
  const std::vector<ExrChannel> channels = {{"R", {0.5f, 1e-20f, 3e5f, -1.0f, 0.0f, 2.0f}},
                                            {"A", {1.0f, 0.0f, 0.25f, 1.0f, 0.0f, 0.5f}},
                                            {"matte.G", {1.0f, 0.5f, 1.0f, 0.1f, 1.0f, 1.0f}}};
  const auto path = temp_path("layers.exr");
  write_exr(path, 3, 2, channels);
  const std::vector<ExrChannel> back = read_exr_channels(path);
  ASSERT_EQ(back.size(), 3u);
  for (const ExrChannel& c : channels) {
    const auto it = std::find_if(back.begin(), back.end(),
                                 [&](const ExrChannel& b) { return b.name == c.name; });
    ASSERT_NE(it, back.end()) << c.name;
    EXPECT_EQ(0, std::memcmp(it->values.data(), c.values.data(), c.values.size() * sizeof(float)));
  }
  // The in-memory form is the file's bytes; RGB readers see R (G and B absent: 0).
  const std::vector<unsigned char> bytes = encode_exr(3, 2, channels);
  EXPECT_GT(bytes.size(), 100u);
  EXPECT_EQ(read_image(path).at(2, 0), Rgb(3e5f, 0.0f, 0.0f));
  EXPECT_THROW(write_exr(temp_path("bad.exr"), 4, 2, channels), std::runtime_error);  // sizes
  EXPECT_THROW(read_image(temp_path("layers.tiff")), std::runtime_error);
}

TEST(ImageIo, MissingAndCorruptExrAreClearErrors) {
  try {
    read_exr(temp_path("does-not-exist.exr"));
    FAIL() << "no exception";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("does-not-exist.exr"), std::string::npos);
  }
  const auto bad = temp_path("corrupt.exr");
  std::ofstream(bad) << "this is not an EXR file";
  EXPECT_THROW(read_exr(bad), std::runtime_error);
}

TEST(ImageIo, PngRoundTripThroughOpenCv) {
  Image image(16, 8);
  for (int y = 0; y < 8; ++y) {
    for (int x = 0; x < 16; ++x)
      image.at(x, y) = Rgb(x / 15.0f, y / 7.0f, 0.25f);
  }
  const Image back = decode_png(encode_png(image));
  ASSERT_EQ(back.width, 16);
  ASSERT_EQ(back.height, 8);
  for (std::size_t i = 0; i < image.size(); ++i) {
    // 8-bit sRGB quantisation: at most half a code value, ≈ 0.5/255 relative near white.
    for (int c = 0; c < 3; ++c)
      EXPECT_NEAR(back.pixels[i][c], image.pixels[i][c], 0.01f);
  }
}

TEST(ImageIo, PngOfNonFiniteAndHugeValuesIsWellDefined) {
  Image image(3, 1);
  image.at(0, 0) = Rgb(NAN, INFINITY, -1.0f);
  image.at(1, 0) = Rgb(1e30f);
  image.at(2, 0) = Rgb(0.5f);
  const Image back = decode_png(encode_png(image, 1.0f));  // exposure +1: 0.5 -> 1.0
  EXPECT_EQ(back.at(0, 0), Rgb(0.0f));
  EXPECT_EQ(back.at(1, 0), Rgb(1.0f));
  EXPECT_NEAR(back.at(2, 0).r, 1.0f, 1e-6f);
}

TEST(ImageIo, WriteImageChoosesByExtension) {
  const Image image(4, 4, Rgb(0.2f));
  write_image(temp_path("a.exr"), image);
  write_image(temp_path("a.PNG"), image);
  EXPECT_TRUE(std::filesystem::exists(temp_path("a.exr")));
  EXPECT_TRUE(std::filesystem::exists(temp_path("a.PNG")));
  EXPECT_THROW(write_image(temp_path("a.jpg"), image), std::runtime_error);
}

}  // namespace
}  // namespace tilf
