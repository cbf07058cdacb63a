#include <tilf/capture/hdr_file.hpp>
#include <tilf/render/image_io.hpp>

#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cctype>
#include <stdexcept>

namespace tilf::capture {
namespace {

std::string lower_extension(const std::filesystem::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext;
}

Image read_rgbe(const std::filesystem::path& path) {
  const cv::Mat m = cv::imread(path.string(), cv::IMREAD_ANYDEPTH | cv::IMREAD_COLOR);
  if (m.empty() || m.type() != CV_32FC3)
    throw std::runtime_error(path.string() + ": cannot read the Radiance .hdr image");
  Image img(m.cols, m.rows);
  for (int y = 0; y < m.rows; ++y)
    for (int x = 0; x < m.cols; ++x) {
      const cv::Vec3f v = m.at<cv::Vec3f>(y, x);
      img.at(x, y) = Rgb(v[2], v[1], v[0]);  // OpenCV's BGR
    }
  return img;
}

}  // namespace

Image read_hdr_file(const std::filesystem::path& path) {
  const std::string ext = lower_extension(path);
  if (ext == ".exr") return read_exr(path);
  if (ext == ".hdr" || ext == ".pic") return read_rgbe(path);
  throw std::runtime_error(path.string() + ": expected an .exr or Radiance .hdr image");
}

}  // namespace tilf::capture
