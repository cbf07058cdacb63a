#include <tilf/render/image_io.hpp>

#include <OpenEXR/ImfChannelList.h>
#include <OpenEXR/ImfFrameBuffer.h>
#include <OpenEXR/ImfHeader.h>
#include <OpenEXR/ImfIO.h>
#include <OpenEXR/ImfInputFile.h>
#include <OpenEXR/ImfOutputFile.h>
#include <OpenEXR/OpenEXRConfig.h>

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/core/version.hpp>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>

namespace tilf {
namespace {

constexpr std::size_t kStride = sizeof(Rgb);

float linear_to_srgb(float c) {
  if (!std::isfinite(c) || c <= 0.0f) return 0.0f;
  if (c >= 1.0f) return 1.0f;
  return c <= 0.0031308f ? 12.92f * c : 1.055f * std::pow(c, 1.0f / 2.4f) - 0.055f;
}

float srgb_to_linear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

cv::Mat to_bgr8(const Image& image, float exposure) {
  const float scale = std::exp2(exposure);
  cv::Mat bgr(image.height, image.width, CV_8UC3);
  for (int y = 0; y < image.height; ++y) {
    auto* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < image.width; ++x) {
      const Rgb c = image.at(x, y) * scale;
      for (int k = 0; k < 3; ++k) {
        const float v = linear_to_srgb(c[2 - k]);  // OpenCV orders channels B, G, R
        row[x][k] = static_cast<unsigned char>(std::lround(v * 255.0f));
      }
    }
  }
  return bgr;
}

}  // namespace

namespace {

// An OpenEXR stream into memory: answers over HTTP need no file.
class MemoryExrStream final : public Imf::OStream {
 public:
  MemoryExrStream() : Imf::OStream("memory") {}
  void write(const char c[], int n) override {
    const auto end = static_cast<std::size_t>(pos_) + static_cast<std::size_t>(n);
    if (bytes_.size() < end) bytes_.resize(end);
    std::copy_n(c, n, bytes_.begin() + static_cast<std::ptrdiff_t>(pos_));
    pos_ = end;
  }
  uint64_t tellp() override { return pos_; }
  void seekp(uint64_t pos) override { pos_ = pos; }
  std::vector<unsigned char> take() { return std::move(bytes_); }

 private:
  std::vector<unsigned char> bytes_;
  uint64_t pos_ = 0;
};

// Writes the image's RGB as float channels, ZIP-compressed, through file (an OutputFile).
void write_rgb_exr(Imf::OutputFile& file, const Image& image) {
  Imf::FrameBuffer fb;
  // OpenEXR's Slice takes a mutable char*, though it only reads when writing.
  auto* base = reinterpret_cast<char*>(const_cast<Rgb*>(image.pixels.data()));
  const std::size_t row = kStride * image.width;
  fb.insert("R", Imf::Slice(Imf::FLOAT, base, kStride, row));
  fb.insert("G", Imf::Slice(Imf::FLOAT, base + sizeof(float), kStride, row));
  fb.insert("B", Imf::Slice(Imf::FLOAT, base + 2 * sizeof(float), kStride, row));
  file.setFrameBuffer(fb);
  file.writePixels(image.height);
}

Imf::Header rgb_exr_header(const Image& image) {
  Imf::Header header(image.width, image.height);
  header.compression() = Imf::ZIP_COMPRESSION;
  for (const char* name : {"R", "G", "B"})
    header.channels().insert(name, Imf::Channel(Imf::FLOAT));
  return header;
}

}  // namespace

void write_exr(const std::filesystem::path& path, const Image& image) {
  if (image.width <= 0 || image.height <= 0) {
    throw std::runtime_error("write_exr " + path.string() + ": empty image");
  }
  try {
    Imf::OutputFile file(path.c_str(), rgb_exr_header(image));
    write_rgb_exr(file, image);
  } catch (const std::exception& e) {
    throw std::runtime_error("write_exr " + path.string() + ": " + e.what());
  }
}

std::vector<unsigned char> encode_exr(const Image& image) {
  if (image.width <= 0 || image.height <= 0) throw std::runtime_error("encode_exr: empty image");
  MemoryExrStream stream;
  try {
    Imf::OutputFile file(stream, rgb_exr_header(image));
    write_rgb_exr(file, image);
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("encode_exr: ") + e.what());
  }
  return stream.take();
}

namespace {

Imf::Header channels_header(int width, int height, const std::vector<ExrChannel>& channels) {
  if (width <= 0 || height <= 0) throw std::runtime_error("empty image");
  Imf::Header header(width, height);
  header.compression() = Imf::ZIP_COMPRESSION;
  const std::size_t n = static_cast<std::size_t>(width) * static_cast<std::size_t>(height);
  for (const ExrChannel& c : channels) {
    if (c.values.size() != n) throw std::runtime_error("channel " + c.name + " has a wrong size");
    header.channels().insert(c.name, Imf::Channel(Imf::FLOAT));
  }
  return header;
}

void write_channels(Imf::OutputFile& file, int width, const std::vector<ExrChannel>& channels) {
  Imf::FrameBuffer fb;
  for (const ExrChannel& c : channels) {
    // OpenEXR's Slice takes a mutable char*, though it only reads when writing.
    auto* base = reinterpret_cast<char*>(const_cast<float*>(c.values.data()));
    fb.insert(c.name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * width));
  }
  file.setFrameBuffer(fb);
  file.writePixels(file.header().dataWindow().size().y + 1);
}

}  // namespace

void write_exr(const std::filesystem::path& path, int width, int height,
               const std::vector<ExrChannel>& channels) {
  try {
    Imf::OutputFile file(path.c_str(), channels_header(width, height, channels));
    write_channels(file, width, channels);
  } catch (const std::exception& e) {
    throw std::runtime_error("write_exr " + path.string() + ": " + e.what());
  }
}

std::vector<unsigned char> encode_exr(int width, int height,
                                      const std::vector<ExrChannel>& channels) {
  MemoryExrStream stream;
  try {
    Imf::OutputFile file(stream, channels_header(width, height, channels));
    write_channels(file, width, channels);
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("encode_exr: ") + e.what());
  }
  return stream.take();
}

namespace {

// Reads an EXR into the frame buffer that slices(header, w, h, origin, fb) fills: w × h pixels,
// addressed in data-window coordinates (origin: the pixel offset that makes a buffer's first
// element the window's top-left pixel).
template <class Slices>
void read_exr_slices(const std::filesystem::path& path, const Slices& slices) {
  if (!std::filesystem::exists(path))
    throw std::runtime_error("read_exr " + path.string() + ": no such file");
  try {
    Imf::InputFile file(path.c_str());
    const Imath::Box2i dw = file.header().dataWindow();
    const int w = dw.max.x - dw.min.x + 1;
    const int h = dw.max.y - dw.min.y + 1;
    Imf::FrameBuffer fb;
    slices(file.header(), w, h, static_cast<std::ptrdiff_t>(dw.min.y) * w + dw.min.x, fb);
    file.setFrameBuffer(fb);
    file.readPixels(dw.min.y, dw.max.y);
  } catch (const std::exception& e) {
    throw std::runtime_error("read_exr " + path.string() + ": " + e.what());
  }
}

}  // namespace

std::vector<ExrChannel> read_exr_channels(const std::filesystem::path& path) {
  std::vector<ExrChannel> out;
  read_exr_slices(path, [&](const Imf::Header& header, int w, int h, std::ptrdiff_t origin,
                            Imf::FrameBuffer& fb) {
    for (auto it = header.channels().begin(); it != header.channels().end(); ++it)
      out.push_back({it.name(), std::vector<float>(static_cast<std::size_t>(w) * h)});
    for (ExrChannel& c : out) {
      char* base = reinterpret_cast<char*>(c.values.data() - origin);
      fb.insert(c.name, Imf::Slice(Imf::FLOAT, base, sizeof(float), sizeof(float) * w));
    }
  });
  return out;
}

Image read_exr(const std::filesystem::path& path) {
  Image image;
  read_exr_slices(
      path, [&](const Imf::Header&, int w, int h, std::ptrdiff_t origin, Imf::FrameBuffer& fb) {
        image = Image(w, h);
        char* base = reinterpret_cast<char*>(image.pixels.data() - origin);
        const std::size_t row = kStride * w;
        // Missing channels read as 0.
        fb.insert("R", Imf::Slice(Imf::FLOAT, base, kStride, row, 1, 1, 0.0));
        fb.insert("G", Imf::Slice(Imf::FLOAT, base + sizeof(float), kStride, row, 1, 1, 0.0));
        fb.insert("B", Imf::Slice(Imf::FLOAT, base + 2 * sizeof(float), kStride, row, 1, 1, 0.0));
      });
  return image;
}

std::vector<unsigned char> encode_png(const Image& image, float exposure) {
  std::vector<unsigned char> bytes;
  if (!cv::imencode(".png", to_bgr8(image, exposure), bytes)) {
    throw std::runtime_error("encode_png: OpenCV could not encode the image");
  }
  return bytes;
}

std::vector<unsigned char> encode_jpeg(const Image& image, float exposure, int quality) {
  std::vector<unsigned char> bytes;
  const std::vector<int> params = {cv::IMWRITE_JPEG_QUALITY, std::clamp(quality, 1, 100)};
  if (!cv::imencode(".jpg", to_bgr8(image, exposure), bytes, params)) {
    throw std::runtime_error("encode_jpeg: OpenCV could not encode the image");
  }
  return bytes;
}

void write_png(const std::filesystem::path& path, const Image& image, float exposure) {
  if (!cv::imwrite(path.string(), to_bgr8(image, exposure))) {
    throw std::runtime_error("write_png " + path.string() + ": OpenCV could not write the file");
  }
}

namespace {

// 8-bit sRGB pixels (OpenCV's B, G, R order) to linear RGB.
Image from_bgr8(const cv::Mat& bgr) {
  Image image(bgr.cols, bgr.rows);
  for (int y = 0; y < bgr.rows; ++y) {
    const auto* row = bgr.ptr<cv::Vec3b>(y);
    for (int x = 0; x < bgr.cols; ++x) {
      for (int k = 0; k < 3; ++k)
        image.at(x, y)[2 - k] = srgb_to_linear(row[x][k] / 255.0f);
    }
  }
  return image;
}

}  // namespace

Image decode_png(const std::vector<unsigned char>& bytes) {
  const cv::Mat bgr = cv::imdecode(bytes, cv::IMREAD_COLOR);
  if (bgr.empty()) throw std::runtime_error("decode_png: not a decodable image");
  return from_bgr8(bgr);
}

namespace {

std::string lower_extension(const std::filesystem::path& path) {
  std::string ext = path.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return std::tolower(c); });
  return ext;
}

}  // namespace

Image read_image(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".exr") return read_exr(path);
  if (ext == ".png") {
    const cv::Mat bgr = cv::imread(path.string(), cv::IMREAD_COLOR);
    if (bgr.empty())
      throw std::runtime_error("read_image " + path.string() + ": not a readable PNG");
    return from_bgr8(bgr);
  }
  throw std::runtime_error("read_image " + path.string() + ": extension must be .exr or .png");
}

void write_image(const std::filesystem::path& path, const Image& image, float exposure) {
  const std::string ext = lower_extension(path);
  if (ext == ".exr") return write_exr(path, image);
  if (ext == ".png") return write_png(path, image, exposure);
  throw std::runtime_error("write_image " + path.string() + ": extension must be .exr or .png");
}

std::string openexr_version() {
  return OPENEXR_VERSION_STRING;
}
std::string opencv_version() {
  return CV_VERSION;
}

}  // namespace tilf
