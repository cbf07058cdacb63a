#pragma once
// Camera intrinsics from views of a calibration board (OpenCV's calibrateCamera, or
// cv::fisheye::calibrate on request). Views whose reprojection RMS stands out from the others
// (a blurred frame, a misdetected corner row) are rejected and the calibration is repeated
// without them, so one bad frame cannot bend the lens model.
#include <tilf/tracking/calibration_board.hpp>
#include <tilf/tracking/camera_model.hpp>

#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <vector>

namespace tilf::tracking {

enum class LensModel { Pinhole, Fisheye };
LensModel parse_lens_model(const std::string& text);  // "pinhole" | "fisheye"
std::string lens_model_name(LensModel model);

struct BoardView {
  std::int64_t frame = 0;           // index of the frame in its source, for reports
  std::vector<glm::dvec2> corners;  // detect_board's
};

struct IntrinsicsOptions {
  LensModel model = LensModel::Pinhole;
  bool fix_aspect_ratio = false;  // fx = fy (OpenCV's CALIB_FIX_ASPECT_RATIO, ratio 1)
  // A view is an outlier when its RMS exceeds outlier_factor × the median view RMS and
  // outlier_min_px; 0 turns rejection off.
  double outlier_factor = 3.0;
  double outlier_min_px = 0.5;
  int min_views = 4;  // fewer usable views is an error
};

struct ViewResidual {
  std::int64_t frame = 0;
  double rms = 0.0;  // px, under the final calibration (a rejected view: its pose solved alone)
  bool rejected = false;
};

struct IntrinsicsCalibration {
  // Pinhole: distortion is Brown–Conrady (k1, k2, p1, p2, k3). Fisheye: distortion[0..3] are
  // OpenCV's fisheye k1..k4 (equidistant model), distortion[4] = 0.
  CameraIntrinsics intrinsics;
  LensModel model = LensModel::Pinhole;
  double rms = 0.0;  // px, over every corner of the views kept
  std::vector<ViewResidual> views;
  int views_used = 0;
};

// Throws std::invalid_argument when fewer than options.min_views views remain (naming how many
// were found and rejected).
IntrinsicsCalibration calibrate_intrinsics(const BoardSpec& board, std::span<const BoardView> views,
                                           int width, int height,
                                           const IntrinsicsOptions& options = {});

// Picks the views worth calibrating from among a stream's detections: a view is kept when its
// corners moved by more than min_motion × the image diagonal (mean over corners) from every
// view kept so far, so a board held still adds one view, not hundreds.
class ViewSelector {
 public:
  ViewSelector(int width, int height, double min_motion = 0.03)
      : min_motion_px_(min_motion * std::hypot(width, height)) {}
  bool offer(const BoardView& view);  // true when kept
  const std::vector<BoardView>& views() const { return views_; }

 private:
  double min_motion_px_;
  std::vector<BoardView> views_;
};

}  // namespace tilf::tracking
