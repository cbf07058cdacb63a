#pragma once
// Synthetic calibration footage for the calibration tests: a chessboard seen from several
// poses through a known camera (render_targets), with lens distortion and read noise.
#include <tilf/tracking/intrinsics_calibration.hpp>
#include <tilf/tracking/synthetic_targets.hpp>

#include <glm/geometric.hpp>

#include <vector>

namespace tilf::tracking::test {

// The camera the synthetic board views are taken with: not square pixels, an off-centre
// principal point and a moderate barrel distortion, so that none of it is a default.
inline CameraIntrinsics synthetic_camera() {
  CameraIntrinsics k;
  k.width = 640;
  k.height = 480;
  k.fx = 560.0;
  k.fy = 566.0;
  k.cx = 324.3;
  k.cy = 236.8;
  k.distortion = {-0.18, 0.06, 0.0008, -0.0006, 0.0};
  return k;
}

// The board's views through camera k, detected; the board target placed so that object
// point 0 is at the board frame's origin.
// At most max_views of them (the first ones).
inline std::vector<BoardView> synthetic_board_views(const BoardSpec& board,
                                                    const CameraIntrinsics& k, double noise,
                                                    std::size_t max_views = 100) {
  PlanarTarget target = chessboard_target(board);
  target.origin = -board_origin_offset(board);
  std::vector<BoardView> views;
  std::int64_t frame = 0;
  for (const CameraPose& pose : calibration_board_poses(board, k)) {
    if (static_cast<std::size_t>(frame) == max_views) break;
    SyntheticViewSettings s;
    s.noise = noise;
    s.seed = static_cast<std::uint64_t>(frame + 1);
    s.supersample = 2;
    const auto pixels = render_targets(k, pose, {&target, 1}, s);
    const GrayView view{k.width, k.height, k.width, pixels.data()};
    if (auto corners = detect_board(board, view)) views.push_back({frame, std::move(*corners)});
    ++frame;
  }
  return views;
}

}  // namespace tilf::tracking::test
