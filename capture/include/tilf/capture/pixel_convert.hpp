#pragma once
// Pure pixel conversions from camera buffer layouts into a Frame's tightly packed Bgr8/Gray8,
// shared by the V4L2 and libcamera sources and testable without a device. YUV input is
// BT.601 limited range (what UVC webcams and most sensors' ISPs deliver); Gray8 output from
// YUV is the raw luma plane, untouched, which is what marker detection wants.
#include <tilf/capture/frame_source.hpp>

#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace tilf::capture {

enum class RawPixelFormat {
  Gray8,   // 1 byte per pixel (V4L2 GREY, libcamera R8)
  Yuyv,    // 4:2:2 packed Y0 U Y1 V (V4L2 YUYV, libcamera YUYV)
  Nv12,    // 4:2:0, a Y plane and an interleaved UV plane (plane1) at half height
  Bgr24,   // bytes B G R (V4L2 BGR24, libcamera RGB888)
  Rgb24,   // bytes R G B (V4L2 RGB24, libcamera BGR888)
  Bgrx32,  // bytes B G R X (libcamera XRGB8888)
  Rgbx32,  // bytes R G B X (libcamera XBGR8888)
};

// One camera buffer: plane0 always, plane1 only for Nv12. Strides are in bytes and may exceed
// the row size (drivers pad rows).
struct RawImage {
  RawPixelFormat format = RawPixelFormat::Gray8;
  int width = 0;
  int height = 0;
  std::span<const std::uint8_t> plane0;
  std::size_t stride0 = 0;
  std::span<const std::uint8_t> plane1;
  std::size_t stride1 = 0;
};

int channels(PixelFormat format);

// Tightly packed pixels of `out` (width * height * channels bytes). Throws
// std::invalid_argument when a plane is smaller than its stride and size require, or a size
// is not positive.
std::vector<std::uint8_t> convert_pixels(const RawImage& in, PixelFormat out);

struct DecodedImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // tightly packed, `out` layout
};

// Decodes one JPEG (an MJPEG frame). Throws std::invalid_argument when it does not decode.
DecodedImage decode_jpeg(std::span<const std::uint8_t> jpeg, PixelFormat out);

}  // namespace tilf::capture
