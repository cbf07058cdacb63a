#pragma once
// A camera's response curve, recovered from an exposure bracket (Debevec and Malik's least
// squares over a smooth parametric curve, camera_response.cpp, or OpenCV's CalibrateRobertson)
// and stored as JSON (docs/capture.md):
//   {"format": "tilf-camera-response", "version": 1, "method": "debevec", "levels": 256,
//    "inverse": [[r, g, b] per pixel level], "fit": {...}}
// `inverse` maps a pixel level to the relative exposure (radiance x time) that produced it, per
// channel, up to one scale shared by all channels.
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/render/math.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace tilf::capture {

enum class ResponseMethod { Debevec, Robertson };
ResponseMethod parse_response_method(const std::string& text);  // "debevec" | "robertson"

// How well the curve explains the bracket: a pixel's exposure estimates from the frames that
// measured it (neither clipped nor black) should agree once divided by exposure time.
struct ResponseFit {
  int pixels = 0;              // sampled pixels seen by two frames or more
  double median_spread = 0.0;  // median over them of the relative spread between frames
  double p95_spread = 0.0;     // its 95th percentile
  bool monotonic = true;       // the curve rises with the pixel level in every channel
};

struct CameraResponse {
  std::string method;
  std::vector<Rgb> inverse;  // one entry per level (256 for 8-bit frames), r, g, b
  ResponseFit fit;

  int levels() const { return static_cast<int>(inverse.size()); }
};

// Recovers the response from an 8-bit bracket (at least two exposures, as load rules).
CameraResponse calibrate_response(const Bracket& bracket, ResponseMethod method);
// The same from frames in memory with their exposure times (s): a camera's bracket
// (take_controlled_bracket) or a recorded one (replay:// with exposure_s).
CameraResponse calibrate_response(const std::vector<Frame>& frames,
                                  const std::vector<double>& times, ResponseMethod method);

// Writes through a temp file and a rename; reading validates size, finiteness, positivity.
void write_camera_response(const std::filesystem::path& path, const CameraResponse& response);
CameraResponse read_camera_response(const std::filesystem::path& path);

}  // namespace tilf::capture
