#include <tilf/capture/pixel_convert.hpp>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <stdexcept>
#include <string>

namespace tilf::capture {
namespace {

std::uint8_t clamp_u8(int v) {
  return static_cast<std::uint8_t>(std::clamp(v, 0, 255));
}

// BT.601 limited range, 8-bit fixed point (the integer form of ITU-R BT.601 as used by
// libv4lconvert and ffmpeg), written as B, G, R.
void yuv_to_bgr(int y, int u, int v, std::uint8_t* bgr) {
  const int c = 298 * (y - 16) + 128;
  const int d = u - 128;
  const int e = v - 128;
  bgr[0] = clamp_u8((c + 516 * d) >> 8);
  bgr[1] = clamp_u8((c - 100 * d - 208 * e) >> 8);
  bgr[2] = clamp_u8((c + 409 * e) >> 8);
}

// BT.601 luma weights (0.114, 0.587, 0.299) in 15-bit fixed point, exactly OpenCV's
// BGR2GRAY, so gray frames agree whichever path produced them.
std::uint8_t luma(int b, int g, int r) {
  return static_cast<std::uint8_t>((3735 * b + 19235 * g + 9798 * r + (1 << 14)) >> 15);
}

void check_plane(std::span<const std::uint8_t> plane, std::size_t stride, std::size_t row_bytes,
                 int rows, const char* name) {
  if (stride < row_bytes) {
    throw std::invalid_argument(std::string(name) + " stride " + std::to_string(stride) +
                                " is less than the row size " + std::to_string(row_bytes));
  }
  const std::size_t need = stride * static_cast<std::size_t>(rows - 1) + row_bytes;
  if (plane.size() < need) {
    throw std::invalid_argument(std::string(name) + " holds " + std::to_string(plane.size()) +
                                " bytes, the image needs " + std::to_string(need));
  }
}

std::size_t bytes_per_pixel(RawPixelFormat f) {
  switch (f) {
    case RawPixelFormat::Gray8:
    case RawPixelFormat::Nv12:
      return 1;
    case RawPixelFormat::Yuyv:
      return 2;
    case RawPixelFormat::Bgr24:
    case RawPixelFormat::Rgb24:
      return 3;
    case RawPixelFormat::Bgrx32:
    case RawPixelFormat::Rgbx32:
      return 4;
  }
  return 1;
}

}  // namespace

int channels(PixelFormat format) {
  return format == PixelFormat::Bgr8 ? 3 : 1;
}

std::vector<std::uint8_t> convert_pixels(const RawImage& in, PixelFormat out) {
  const int w = in.width;
  const int h = in.height;
  if (w <= 0 || h <= 0)
    throw std::invalid_argument("image size " + std::to_string(w) + "x" + std::to_string(h));
  const std::size_t half_w = (static_cast<std::size_t>(w) + 1) / 2;
  const std::size_t row0 = in.format == RawPixelFormat::Yuyv
                               ? half_w * 4  // macropixels of two pixels
                               : static_cast<std::size_t>(w) * bytes_per_pixel(in.format);
  check_plane(in.plane0, in.stride0, row0, h, "plane 0");
  if (in.format == RawPixelFormat::Nv12)
    check_plane(in.plane1, in.stride1, half_w * 2, (h + 1) / 2, "plane 1");

  const int ch = channels(out);
  std::vector<std::uint8_t> dst(static_cast<std::size_t>(w) * h * ch);
  for (int y = 0; y < h; ++y) {
    const std::uint8_t* src = in.plane0.data() + in.stride0 * y;
    std::uint8_t* d = dst.data() + static_cast<std::size_t>(y) * w * ch;
    const std::uint8_t* uv =
        in.format == RawPixelFormat::Nv12 ? in.plane1.data() + in.stride1 * (y / 2) : nullptr;
    for (int x = 0; x < w; ++x, d += ch) {
      switch (in.format) {
        case RawPixelFormat::Gray8:
          if (ch == 1)
            d[0] = src[x];
          else
            d[0] = d[1] = d[2] = src[x];
          break;
        case RawPixelFormat::Yuyv: {
          const std::uint8_t* m = src + (x / 2) * 4;
          const int luma_y = m[(x % 2) * 2];
          if (ch == 1)
            d[0] = static_cast<std::uint8_t>(luma_y);
          else
            yuv_to_bgr(luma_y, m[1], m[3], d);
          break;
        }
        case RawPixelFormat::Nv12: {
          if (ch == 1)
            d[0] = src[x];
          else
            yuv_to_bgr(src[x], uv[(x / 2) * 2], uv[(x / 2) * 2 + 1], d);
          break;
        }
        case RawPixelFormat::Bgr24:
        case RawPixelFormat::Bgrx32:
        case RawPixelFormat::Rgb24:
        case RawPixelFormat::Rgbx32: {
          const std::uint8_t* p = src + x * bytes_per_pixel(in.format);
          const bool rgb =
              in.format == RawPixelFormat::Rgb24 || in.format == RawPixelFormat::Rgbx32;
          const int b = rgb ? p[2] : p[0];
          const int r = rgb ? p[0] : p[2];
          if (ch == 1) {
            d[0] = luma(b, p[1], r);
          } else {
            d[0] = static_cast<std::uint8_t>(b);
            d[1] = p[1];
            d[2] = static_cast<std::uint8_t>(r);
          }
          break;
        }
      }
    }
  }
  return dst;
}

DecodedImage decode_jpeg(std::span<const std::uint8_t> jpeg, PixelFormat out) {
  if (jpeg.empty()) throw std::invalid_argument("empty JPEG frame");
  // cv::Mat over the caller's bytes: imdecode only reads them.
  const cv::Mat encoded(1, static_cast<int>(jpeg.size()), CV_8UC1,
                        const_cast<std::uint8_t*>(jpeg.data()));
  const cv::Mat img =
      cv::imdecode(encoded, out == PixelFormat::Bgr8 ? cv::IMREAD_COLOR : cv::IMREAD_GRAYSCALE);
  if (img.empty())
    throw std::invalid_argument("JPEG frame of " + std::to_string(jpeg.size()) +
                                " bytes does not decode");
  DecodedImage d;
  d.width = img.cols;
  d.height = img.rows;
  const std::size_t row = static_cast<std::size_t>(img.cols) * img.elemSize();
  d.pixels.resize(row * img.rows);
  for (int y = 0; y < img.rows; ++y)
    std::copy_n(img.ptr<std::uint8_t>(y), row, d.pixels.data() + row * y);
  return d;
}

}  // namespace tilf::capture
