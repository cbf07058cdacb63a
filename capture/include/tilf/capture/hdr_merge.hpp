#pragma once
// Linear HDR from an exposure bracket. Each frame's pixel channel that is clipped or black is
// ignored; the others are combined in inverse proportion to the variance of their radiance
// estimate, which grows with the sensor's noise (read and photon noise, the quantisation step
// through the response's slope) and falls with the square of the exposure time. A long
// exposure that is not clipped therefore outweighs a short one whose levels are mostly noise;
// a hat over pixel values alone would weigh them alike.
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/render/image.hpp>

#include <optional>
#include <string>
#include <vector>

namespace tilf::capture {

struct MergeOptions {
  bool align = false;  // AlignMTB: shift each frame onto the middle exposure
  // Noise model of the weights, relative to the response's value at the top level.
  double read_noise = 2e-3;  // standard deviation
  double shot_noise = 1e-3;  // variance per unit of signal
};

struct FrameReport {
  std::string name;
  double exposure_time = 0.0;
  double clipped = 0.0;          // fraction of pixels with a clipped channel
  double black = 0.0;            // fraction of pixels with a black channel
  int shift_x = 0, shift_y = 0;  // alignment applied (pixels)
  bool aligned = true;  // false: its median was clipped or black, so it kept its neighbour's shift
};

struct MergeReport {
  std::vector<FrameReport> frames;
  std::string response;              // "file", "recovered (debevec)", "linear (16-bit)"
  double clipped_everywhere = 0.0;   // fraction of pixels clipped in every frame (a lower bound)
  double black_everywhere = 0.0;     // fraction of pixels black in every frame
  double dynamic_range_stops = 0.0;  // log2(brightest / darkest measured pixel luminance)
};

struct HdrImage {
  Image image;  // linear; units: the response's relative exposure per second
  MergeReport report;
};

// From files. response: the camera's curve; without one an 8-bit bracket recovers its own
// (Debevec) and a 16-bit bracket is taken as linear.
HdrImage merge_bracket(const Bracket& bracket, const std::optional<CameraResponse>& response,
                       const MergeOptions& options = {});
// From frames in memory (a capture session), with their exposure times.
HdrImage merge_frames(const std::vector<Frame>& frames, const std::vector<double>& times,
                      const std::optional<CameraResponse>& response,
                      const MergeOptions& options = {});

}  // namespace tilf::capture
