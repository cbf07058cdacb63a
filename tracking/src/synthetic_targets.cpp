#include <tilf/tracking/synthetic_targets.hpp>

#include <tbb/parallel_for.h>

#include <glm/geometric.hpp>
#include <glm/matrix.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

namespace tilf::tracking {
namespace {

// The target's cell value where the ray hits it nearest, or -1.
double shade(std::span<const PlanarTarget> targets, const glm::dvec3& from, const glm::dvec3& dir,
             const SyntheticViewSettings& s) {
  double nearest = std::numeric_limits<double>::infinity();
  double value = -1.0;
  for (const PlanarTarget& t : targets) {
    const glm::dvec3 n = t.world_from_target[2];
    const double denom = glm::dot(dir, n);
    if (std::abs(denom) < 1e-12) continue;
    const double dist = glm::dot(t.origin - from, n) / denom;
    if (!(dist > 0.0) || dist >= nearest) continue;
    const glm::dvec3 local = glm::transpose(t.world_from_target) * (from + dist * dir - t.origin);
    const double u = local.x / t.cell + 0.5 * t.cols;
    const double v = local.y / t.cell + 0.5 * t.rows;
    if (u < 0.0 || v < 0.0 || u >= t.cols || v >= t.rows) continue;
    const auto idx = static_cast<std::size_t>(static_cast<int>(v) * t.cols + static_cast<int>(u));
    nearest = dist;
    value = s.black + (s.white - s.black) * (t.cells[idx] / 255.0);
  }
  return value;
}

}  // namespace

PlanarTarget chessboard_target(const BoardSpec& board) {
  PlanarTarget t;
  t.cell = board.square;
  t.cols = board.cols + 3;  // cols + 1 squares, one of margin each side
  t.rows = board.rows + 3;
  t.cells.assign(static_cast<std::size_t>(t.cols * t.rows), 255);
  for (int r = 1; r < t.rows - 1; ++r) {
    for (int c = 1; c < t.cols - 1; ++c) {
      if ((r + c) % 2 == 0) t.cells[static_cast<std::size_t>(r * t.cols + c)] = 0;
    }
  }
  return t;
}

glm::dvec3 board_origin_offset(const BoardSpec& board) {
  // Inner corner (0, 0) is two squares in from the target's top-left corner.
  return {(2.0 - 0.5 * (board.cols + 3)) * board.square,
          (2.0 - 0.5 * (board.rows + 3)) * board.square, 0.0};
}

std::vector<CameraPose> calibration_board_poses(const BoardSpec& board, const CameraIntrinsics& k) {
  const glm::dvec3 centre{0.5 * (board.cols - 1) * board.square,
                          0.5 * (board.rows - 1) * board.square, 0.0};
  const double width = (board.cols + 1) * board.square;  // of the squares
  const double height = (board.rows + 1) * board.square;
  // The board across half the image, or down half of it if that is farther (a wide image).
  const double base = std::max(width * k.fx / (0.5 * k.width), height * k.fy / (0.5 * k.height));
  std::vector<CameraPose> out;
  int i = 0;
  for (const double yaw : {-45.0, -22.0, 0.0, 22.0, 45.0}) {
    for (const double pitch : {-35.0, 0.0, 35.0}) {
      for (const double roll : {-20.0, 20.0}) {
        ++i;
        if (yaw == 0.0 && pitch == 0.0 && roll > 0.0) continue;
        const double a = glm::radians(yaw), b = glm::radians(pitch), r = glm::radians(roll);
        // The direction from the aim point back to the camera.
        const glm::dvec3 back{std::sin(a) * std::cos(b), std::sin(b), -std::cos(a) * std::cos(b)};
        // Aim off the centre, against the turn, so the board reaches the image's edges.
        const glm::dvec3 aim =
            centre + width * glm::dvec3(-0.25 * std::sin(a) + 0.075 * (i % 3 - 1),
                                        -0.2 * std::sin(b) + 0.075 * (i % 2), 0.0);
        const double dist = base * (0.8 + 0.14 * (i % 4));
        const glm::dvec3 up{std::sin(r), -std::cos(r), 0.0};
        out.push_back(CameraPose::look_at(Vec3(aim + dist * back), Vec3(aim), Vec3(up)));
      }
    }
  }
  return out;
}

PlanarTarget apriltag_target(const TagDetector& family, int id, double size) {
  const TagDetector::Cells cells = family.tag_cells(id);
  PlanarTarget t;
  t.cols = t.rows = cells.side;
  t.cell = size / (cells.side - 2);  // the black square spans side - 2 cells
  t.cells = cells.values;
  return t;
}

std::vector<std::uint8_t> render_targets(const CameraIntrinsics& k, const CameraPose& pose,
                                         std::span<const PlanarTarget> targets,
                                         const SyntheticViewSettings& s) {
  std::vector<std::uint8_t> out(static_cast<std::size_t>(k.width) * k.height);
  const int ss = std::max(1, s.supersample);
  tbb::parallel_for(0, k.height, [&](int y) {
    // One generator per row, seeded by the row: the image does not depend on the threads.
    std::mt19937_64 rng(s.seed * 0x9E3779B97F4A7C15ull + static_cast<std::uint64_t>(y));
    std::normal_distribution<double> noise(0.0, s.noise);
    // Stratified jitter: a regular sub-pixel grid would quantise edge positions to
    // 1 / supersample px, a bias the corner finder would inherit.
    std::uniform_real_distribution<double> jitter(0.0, 1.0);
    for (int x = 0; x < k.width; ++x) {
      double sum = 0.0;
      for (int j = 0; j < ss; ++j) {
        for (int i = 0; i < ss; ++i) {
          const glm::dvec2 px{x - 0.5 + (i + jitter(rng)) / ss, y - 0.5 + (j + jitter(rng)) / ss};
          const glm::dvec2 u = undistort_pixel(k, px);
          const glm::dvec3 dir =
              pose.world_from_camera * glm::dvec3((u.x - k.cx) / k.fx, (u.y - k.cy) / k.fy, 1.0);
          const double v = shade(targets, pose.position, dir, s);
          sum += v < 0.0 ? s.background : v;
        }
      }
      const double level = sum / (ss * ss) + (s.noise > 0.0 ? noise(rng) : 0.0);
      out[static_cast<std::size_t>(y) * k.width + x] =
          static_cast<std::uint8_t>(std::clamp(std::lround(level), 0l, 255l));
    }
  });
  return out;
}

}  // namespace tilf::tracking
