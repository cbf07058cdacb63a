#pragma once
// Synthetic views of flat printed targets (a calibration chessboard, AprilTags on the walls)
// through a known camera, lens distortion included: the truth the calibration is measured
// against (tests) and the calibration clip of the main job. Each output pixel is averaged over
// supersample² sub-pixel rays, each ray undistorted through the camera model and intersected
// with the targets; Gaussian read noise and 8-bit rounding follow.
#include <tilf/tracking/calibration_board.hpp>
#include <tilf/tracking/camera_model.hpp>

#include <glm/mat3x3.hpp>
#include <glm/vec3.hpp>

#include <cstdint>
#include <span>
#include <vector>

namespace tilf::tracking {

// A grid of cells on a plane: frame as AprilTag's (x right, y down, z into the target), the
// grid centred on origin, cells row-major from the top-left (x grows along a row).
struct PlanarTarget {
  glm::dvec3 origin{0.0};
  glm::dmat3 world_from_target{1.0};
  double cell = 0.01;  // m
  int cols = 0;
  int rows = 0;
  std::vector<std::uint8_t> cells;  // 0 black .. 255 white
};

// The board with one white square of margin all round; its first inner corner (object point
// 0 of BoardSpec) sits at board_origin_offset() in the target frame.
PlanarTarget chessboard_target(const BoardSpec& board);
glm::dvec3 board_origin_offset(const BoardSpec& board);

// An AprilTag of the detector's family: size is the edge of its black square.
PlanarTarget apriltag_target(const TagDetector& family, int id, double size);

// 29 camera poses in the board's frame (x right, y down, z away from the camera) for a
// calibration clip: the camera aims at points spread over the board from distances at which
// the board spans about half the image (across, or down if that is farther), turned up to 45° about
// both axes and rolled ±20°, so the board covers the middle and the corners of the image at many
// tilts (the principal point is only as good as the spread of tilts).
std::vector<CameraPose> calibration_board_poses(const BoardSpec& board, const CameraIntrinsics& k);

struct SyntheticViewSettings {
  int supersample = 4;
  double noise = 1.0;  // σ, 8-bit levels
  std::uint64_t seed = 1;
  double black = 25.0;       // levels of a black cell
  double white = 220.0;      // of a white cell
  double background = 90.0;  // where no target is hit
};

// 8-bit gray, k.width × k.height, tightly packed. pose: the camera in the frame of the
// targets (the scene, or the board's own).
std::vector<std::uint8_t> render_targets(const CameraIntrinsics& k, const CameraPose& pose,
                                         std::span<const PlanarTarget> targets,
                                         const SyntheticViewSettings& settings = {});

}  // namespace tilf::tracking
