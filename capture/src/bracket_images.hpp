#pragma once
// The frames of a bracket, read and checked together (every error names the file): at least
// two, all readable, one size, one depth (8 or 16 bits), distinct exposure times. Gray frames
// become BGR.
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/frame_source.hpp>

#include <opencv2/core.hpp>

#include <vector>

namespace tilf::capture {

struct BracketImages {
  std::vector<cv::Mat> frames;  // CV_8UC3 or CV_16UC3
  std::vector<double> times;    // seconds
  std::vector<std::string> names;
};

BracketImages load_bracket_images(const Bracket& bracket);
// The same checks on frames already in memory (a capture session's).
BracketImages bracket_from_frames(const std::vector<Frame>& frames,
                                  const std::vector<double>& times);

// The inverse response OpenCV recovers from 8-bit frames (camera_response.cpp), r, g, b.
std::vector<Rgb> recover_inverse_response(const BracketImages& b, ResponseMethod method);

// Top pixel level of the frames' depth: 255 or 65535.
inline double max_level(const cv::Mat& m) {
  return m.depth() == CV_16U ? 65535.0 : 255.0;
}

// A pixel level that measures light: neither clipped (within 2 % of the top, where noise and
// the shoulder of the tone curve leave no information) nor black (within 2 % of zero).
inline bool is_clipped_level(double z, double top) {
  return z >= 0.98 * top;
}
inline bool is_black_level(double z, double top) {
  return z <= 0.02 * top;
}

}  // namespace tilf::capture
