#pragma once
// A calibration target and its detection in a gray image. Spec text (tilf calibrate --board):
//   chessboard:COLSxROWS:SQUARE   inner corners across and down, square edge in metres
// e.g. chessboard:9x6:0.025 (OpenCV's sample board). Corners are found by OpenCV
// (findChessboardCorners, then cornerSubPix) in its row-major order and in pixel coordinates
// with the centre of pixel (i, j) at (i, j), as camera_model.hpp.
#include <tilf/tracking/tag_detector.hpp>

#include <glm/vec2.hpp>
#include <glm/vec3.hpp>

#include <optional>
#include <string>
#include <vector>

namespace tilf::tracking {

struct BoardSpec {
  int cols = 0;         // inner corners across
  int rows = 0;         // inner corners down
  double square = 0.0;  // m
  std::string text;     // as given, for reports

  int corner_count() const { return cols * rows; }
  // The inner corners on the board's plane (z = 0), x along a row, y down the rows, in the
  // order detect_board returns them.
  std::vector<glm::dvec3> object_points() const;
};

// Throws std::invalid_argument naming the part that is wrong ("--board: ... rows must be
// at least 2"); charuco: and aprilgrid: are recognised and refused as not supported yet.
BoardSpec parse_board_spec(const std::string& text);

// The board's inner corners, or nullopt when the whole board is not in the image.
// refine_half_window: cornerSubPix's half window (px); 0 picks 0.4 × the corner spacing (at
// most 11), since a window reaching the neighbouring corners drags the estimate (OpenCV's
// sample uses 11 whatever the board's size).
std::optional<std::vector<glm::dvec2>> detect_board(const BoardSpec& board, const GrayView& image,
                                                    int refine_half_window = 0);

}  // namespace tilf::tracking
