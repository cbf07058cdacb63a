#pragma once
// Image files: linear float EXR (OpenEXR) for HDR data, tone-mapped sRGB PNG (OpenCV) for
// viewing. Errors are std::runtime_error naming the file.
#include <tilf/render/image.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace tilf {

// Writes R, G, B as 32-bit float channels, ZIP-compressed; reading it back is bit-exact.
void write_exr(const std::filesystem::path& path, const Image& image);
// The same file's bytes, written in memory.
std::vector<unsigned char> encode_exr(const Image& image);
// Reads the R, G, B channels of any EXR (half or float) as float.
Image read_exr(const std::filesystem::path& path);

// One named float channel of a multichannel EXR, one value per pixel, row-major.
struct ExrChannel {
  std::string name;
  std::vector<float> values;
};
// Writes the channels (each width × height values) as 32-bit floats, ZIP-compressed.
void write_exr(const std::filesystem::path& path, int width, int height,
               const std::vector<ExrChannel>& channels);
std::vector<unsigned char> encode_exr(int width, int height,
                                      const std::vector<ExrChannel>& channels);
// Every channel of an EXR, as float, in the file's (alphabetical) order.
std::vector<ExrChannel> read_exr_channels(const std::filesystem::path& path);
// Reads an EXR (linear) or a PNG (inverse sRGB curve) by the path's extension.
Image read_image(const std::filesystem::path& path);

// 8-bit sRGB after scaling by 2^exposure and clamping; NaN/Inf pixels are written black.
std::vector<unsigned char> encode_png(const Image& image, float exposure = 0.0f);
void write_png(const std::filesystem::path& path, const Image& image, float exposure = 0.0f);
// The same 8-bit sRGB as baseline JPEG (quality 1..100): a fifth of a PNG's bytes for a
// progressive preview.
std::vector<unsigned char> encode_jpeg(const Image& image, float exposure = 0.0f, int quality = 90);
// Decodes an 8-bit PNG back to linear RGB in [0, 1] (inverse sRGB curve).
Image decode_png(const std::vector<unsigned char>& bytes);

// Writes EXR or PNG by the path's extension (.exr, .png); anything else is an error.
void write_image(const std::filesystem::path& path, const Image& image, float exposure = 0.0f);

std::string openexr_version();
std::string opencv_version();

}  // namespace tilf
