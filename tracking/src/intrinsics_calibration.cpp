#include <tilf/tracking/intrinsics_calibration.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>

#include <glm/geometric.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tilf::tracking {
namespace {

using Points2 = std::vector<std::vector<cv::Point2f>>;
using Points3 = std::vector<std::vector<cv::Point3f>>;

struct Fit {
  cv::Matx33d k;
  std::vector<double> dist;
  std::vector<double> view_rms;
};

double median(std::vector<double> v) {
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  return v[v.size() / 2];
}

double view_rms(const std::vector<cv::Point2f>& seen, const std::vector<cv::Point2f>& projected) {
  double sum = 0.0;
  for (std::size_t i = 0; i < seen.size(); ++i) {
    const cv::Point2f d = seen[i] - projected[i];
    sum += static_cast<double>(d.dot(d));
  }
  return std::sqrt(sum / static_cast<double>(seen.size()));
}

Fit fit_pinhole(const Points3& obj, const Points2& img, cv::Size size, bool fix_aspect) {
  cv::Mat k = cv::Mat::eye(3, 3, CV_64F), dist;
  std::vector<cv::Mat> rvecs, tvecs;
  cv::calibrateCamera(obj, img, size, k, dist, rvecs, tvecs,
                      fix_aspect ? cv::CALIB_FIX_ASPECT_RATIO : 0);
  Fit f{cv::Matx33d(k), std::vector<double>(dist.begin<double>(), dist.end<double>()), {}};
  for (std::size_t v = 0; v < obj.size(); ++v) {
    std::vector<cv::Point2f> p;
    cv::projectPoints(obj[v], rvecs[v], tvecs[v], k, dist, p);
    f.view_rms.push_back(view_rms(img[v], p));
  }
  return f;
}

Fit fit_fisheye(const Points3& obj, const Points2& img, cv::Size size) {
  cv::Matx33d k;
  cv::Vec4d dist;
  std::vector<cv::Vec3d> rvecs, tvecs;
  const int flags = cv::fisheye::CALIB_RECOMPUTE_EXTRINSIC | cv::fisheye::CALIB_FIX_SKEW;
  cv::fisheye::calibrate(obj, img, size, k, dist, rvecs, tvecs, flags);
  Fit f{k, {dist[0], dist[1], dist[2], dist[3], 0.0}, {}};
  for (std::size_t v = 0; v < obj.size(); ++v) {
    std::vector<cv::Point2f> p;
    cv::fisheye::projectPoints(obj[v], p, rvecs[v], tvecs[v], k, dist);
    f.view_rms.push_back(view_rms(img[v], p));
  }
  return f;
}

// A view left out of the fit, measured under the fitted lens: its board pose solved alone.
double rms_of_left_out(const Fit& fit, LensModel model, const std::vector<cv::Point3f>& obj,
                       const std::vector<cv::Point2f>& img) {
  cv::Vec3d rvec, tvec;
  std::vector<cv::Point2f> p;
  if (model == LensModel::Fisheye) {
    const cv::Vec4d d(fit.dist[0], fit.dist[1], fit.dist[2], fit.dist[3]);
    std::vector<cv::Point2f> ideal;
    cv::fisheye::undistortPoints(img, ideal, fit.k, d, cv::noArray(), fit.k);
    cv::solvePnP(obj, ideal, fit.k, cv::noArray(), rvec, tvec);
    cv::fisheye::projectPoints(obj, p, rvec, tvec, fit.k, d);
  } else {
    cv::solvePnP(obj, img, fit.k, fit.dist, rvec, tvec);
    cv::projectPoints(obj, rvec, tvec, fit.k, fit.dist, p);
  }
  return view_rms(img, p);
}

// Overall RMS over every corner: views have equal corner counts, so it is the RMS of the
// views' RMS values.
double overall_rms(const std::vector<double>& view_rms) {
  double sum = 0.0;
  for (double r : view_rms)
    sum += r * r;
  return std::sqrt(sum / static_cast<double>(view_rms.size()));
}

void require_views(int have, int rejected, int need) {
  if (have >= need) return;
  throw std::invalid_argument(
      "too few board views: " + std::to_string(have) + " usable" +
      (rejected > 0 ? " (" + std::to_string(rejected) + " rejected as outliers)" : "") +
      ", need at least " + std::to_string(need) +
      " (show the whole board in more frames, at different angles)");
}

}  // namespace

LensModel parse_lens_model(const std::string& text) {
  if (text == "pinhole") return LensModel::Pinhole;
  if (text == "fisheye") return LensModel::Fisheye;
  throw std::invalid_argument("--model: '" + text + "' is not pinhole or fisheye");
}

std::string lens_model_name(LensModel model) {
  return model == LensModel::Fisheye ? "fisheye" : "pinhole";
}

IntrinsicsCalibration calibrate_intrinsics(const BoardSpec& board, std::span<const BoardView> views,
                                           int width, int height,
                                           const IntrinsicsOptions& options) {
  std::vector<cv::Point3f> object;
  for (const glm::dvec3& p : board.object_points())
    object.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y), 0.0f);
  for (const BoardView& v : views) {
    if (static_cast<int>(v.corners.size()) != board.corner_count())
      throw std::invalid_argument("board view of frame " + std::to_string(v.frame) + " has " +
                                  std::to_string(v.corners.size()) + " corners, the board " +
                                  std::to_string(board.corner_count()));
  }
  std::vector<bool> rejected(views.size(), false);
  int n_rejected = 0;
  for (;;) {
    Points3 obj;
    Points2 img;
    std::vector<std::size_t> index;
    for (std::size_t i = 0; i < views.size(); ++i) {
      if (rejected[i]) continue;
      obj.push_back(object);
      img.emplace_back();
      for (const glm::dvec2& c : views[i].corners)
        img.back().emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
      index.push_back(i);
    }
    require_views(static_cast<int>(obj.size()), n_rejected, options.min_views);
    const cv::Size size(width, height);
    const Fit fit = options.model == LensModel::Fisheye
                        ? fit_fisheye(obj, img, size)
                        : fit_pinhole(obj, img, size, options.fix_aspect_ratio);
    // Reject the worst outlier only, then refit: a bad view inflates the others' errors.
    const double limit =
        std::max(options.outlier_factor * median(fit.view_rms), options.outlier_min_px);
    const auto worst = std::max_element(fit.view_rms.begin(), fit.view_rms.end());
    if (options.outlier_factor > 0.0 && *worst > limit &&
        static_cast<int>(obj.size()) > options.min_views) {
      rejected[index[static_cast<std::size_t>(worst - fit.view_rms.begin())]] = true;
      ++n_rejected;
      continue;
    }
    IntrinsicsCalibration out;
    out.model = options.model;
    out.intrinsics.width = width;
    out.intrinsics.height = height;
    out.intrinsics.fx = fit.k(0, 0);
    out.intrinsics.fy = fit.k(1, 1);
    out.intrinsics.cx = fit.k(0, 2);
    out.intrinsics.cy = fit.k(1, 2);
    for (std::size_t i = 0; i < std::min<std::size_t>(5, fit.dist.size()); ++i)
      out.intrinsics.distortion[i] = fit.dist[i];
    out.rms = overall_rms(fit.view_rms);
    out.views_used = static_cast<int>(obj.size());
    std::size_t kept = 0;
    for (std::size_t i = 0; i < views.size(); ++i) {
      if (rejected[i]) {
        std::vector<cv::Point2f> seen;
        for (const glm::dvec2& c : views[i].corners)
          seen.emplace_back(static_cast<float>(c.x), static_cast<float>(c.y));
        out.views.push_back(
            {views[i].frame, rms_of_left_out(fit, options.model, object, seen), true});
      } else {
        out.views.push_back({views[i].frame, fit.view_rms[kept++], false});
      }
    }
    return out;
  }
}

bool ViewSelector::offer(const BoardView& view) {
  for (const BoardView& kept : views_) {
    if (kept.corners.size() != view.corners.size()) continue;
    double sum = 0.0;
    for (std::size_t i = 0; i < view.corners.size(); ++i)
      sum += glm::length(view.corners[i] - kept.corners[i]);
    if (sum / static_cast<double>(view.corners.size()) <= min_motion_px_) return false;
  }
  views_.push_back(view);
  return true;
}

}  // namespace tilf::tracking
