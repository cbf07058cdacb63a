#include "bracket_images.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <set>
#include <stdexcept>

namespace tilf::capture {
namespace {

std::string dims(const cv::Mat& m) {
  return std::to_string(m.cols) + "x" + std::to_string(m.rows);
}

void check_together(const BracketImages& b) {
  if (b.frames.size() < 2)
    throw std::invalid_argument(
        "a bracket needs at least two exposures (got " + std::to_string(b.frames.size()) +
        (b.names.empty() ? std::string(")") : ": " + b.names.front() + ")"));
  std::set<double> seen;
  for (std::size_t i = 0; i < b.frames.size(); ++i) {
    const cv::Mat& m = b.frames[i];
    const cv::Mat& first = b.frames.front();
    if (m.size() != first.size())
      throw std::invalid_argument(b.names[i] + ": " + dims(m) + " but " + b.names.front() + " is " +
                                  dims(first) + " (a bracket's frames share one size)");
    if (m.depth() != first.depth())
      throw std::invalid_argument(b.names[i] + ": bit depth differs from " + b.names.front());
    if (!(b.times[i] > 0.0))
      throw std::invalid_argument(b.names[i] + ": exposure time must be > 0");
    if (!seen.insert(b.times[i]).second)
      throw std::invalid_argument(b.names[i] + ": exposure time " + std::to_string(b.times[i]) +
                                  " s repeats another frame's (a bracket needs distinct times)");
  }
}

}  // namespace

BracketImages load_bracket_images(const Bracket& bracket) {
  BracketImages b;
  for (const BracketFrame& f : bracket.frames) {
    const std::string name = f.file.string();
    cv::Mat m = cv::imread(name, cv::IMREAD_ANYDEPTH | cv::IMREAD_ANYCOLOR);
    if (m.empty()) throw std::runtime_error(name + ": cannot read the image");
    if (m.depth() != CV_8U && m.depth() != CV_16U)
      throw std::invalid_argument(name + ": expected 8- or 16-bit pixels");
    if (m.channels() == 1) cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
    if (m.channels() == 4) cv::cvtColor(m, m, cv::COLOR_BGRA2BGR);
    if (m.channels() != 3) throw std::invalid_argument(name + ": expected 1, 3 or 4 channels");
    b.frames.push_back(std::move(m));
    b.times.push_back(f.exposure_time);
    b.names.push_back(name);
  }
  check_together(b);
  return b;
}

BracketImages bracket_from_frames(const std::vector<Frame>& frames,
                                  const std::vector<double>& times) {
  if (frames.size() != times.size())
    throw std::invalid_argument("bracket: one exposure time per frame");
  BracketImages b;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    const Frame& f = frames[i];
    const int type = f.format == PixelFormat::Gray8 ? CV_8UC1 : CV_8UC3;
    cv::Mat m =
        cv::Mat(f.height, f.width, type, const_cast<std::uint8_t*>(f.pixels.data())).clone();
    if (f.format == PixelFormat::Gray8) cv::cvtColor(m, m, cv::COLOR_GRAY2BGR);
    b.frames.push_back(std::move(m));
    b.times.push_back(times[i]);
    b.names.push_back("frame " + std::to_string(f.sequence));
  }
  check_together(b);
  return b;
}

}  // namespace tilf::capture
