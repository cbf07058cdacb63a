#pragma once
// Private to tracking/src: the camera model in OpenCV's terms, shared by the PnP callers.
#include <tilf/tracking/camera_model.hpp>

#include <opencv2/core.hpp>

#include <glm/mat3x3.hpp>

namespace tilf::tracking::detail {

inline cv::Mat camera_matrix(const CameraIntrinsics& k) {
  return (cv::Mat_<double>(3, 3) << k.fx, 0.0, k.cx, 0.0, k.fy, k.cy, 0.0, 0.0, 1.0);
}

// k1, k2, p1, p2, k3 (a copy: OpenCV may not write through it, but takes a non-const Mat).
inline cv::Mat distortion_of(const CameraIntrinsics& k) {
  return cv::Mat(1, 5, CV_64F, const_cast<double*>(k.distortion.data())).clone();
}

// A 3x3 CV_64F rotation as glm's column-major matrix.
inline glm::dmat3 to_glm(const cv::Mat& r) {
  glm::dmat3 m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j)
      m[j][i] = r.at<double>(i, j);
  }
  return m;
}

}  // namespace tilf::tracking::detail
