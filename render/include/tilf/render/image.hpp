#pragma once
// Linear float RGB image, row-major from the top-left pixel.
#include <tilf/render/math.hpp>

#include <cstddef>
#include <stdexcept>
#include <string>
#include <vector>

namespace tilf {

struct Image {
  int width = 0;
  int height = 0;
  std::vector<Rgb> pixels;

  Image() = default;
  Image(int w, int h, Rgb fill = Rgb(0.0f))
      : width(w), height(h), pixels(static_cast<std::size_t>(w) * h, fill) {}

  Rgb& at(int x, int y) { return pixels[static_cast<std::size_t>(y) * width + x]; }
  const Rgb& at(int x, int y) const { return pixels[static_cast<std::size_t>(y) * width + x]; }
  std::size_t size() const { return pixels.size(); }
};

// The mean of each whole fx × fy block: in.width and in.height must be multiples of w and h.
inline Image box_downsample(const Image& in, int w, int h) {
  if (w <= 0 || h <= 0 || in.width % w != 0 || in.height % h != 0)
    throw std::invalid_argument("box_downsample: " + std::to_string(in.width) + "x" +
                                std::to_string(in.height) + " is not a multiple of " +
                                std::to_string(w) + "x" + std::to_string(h));
  const int fx = in.width / w, fy = in.height / h;
  Image out(w, h);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Rgb sum(0.0f);
      for (int j = 0; j < fy; ++j)
        for (int i = 0; i < fx; ++i)
          sum += in.at(x * fx + i, y * fy + j);
      out.at(x, y) = sum / static_cast<float>(fx * fy);
    }
  }
  return out;
}

}  // namespace tilf
