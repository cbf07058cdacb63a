#pragma once
// Frames in, calibration views out: the board's views from a frame source (a replay clip, or a
// live camera while the board is moved about, keeping only views that add something) or from
// still photographs; and the clip writer the synthetic calibration footage goes through.
#include <tilf/capture/frame_source.hpp>
#include <tilf/tracking/intrinsics_calibration.hpp>

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

namespace tilf::tracking {

struct BoardCollectOptions {
  std::int64_t max_frames = 0;  // frames read at most (0: to the end of the source)
  int max_views = 60;           // stop once this many views are kept
  double min_motion = 0.03;     // ViewSelector's, × the image diagonal
  int refine_half_window = 0;   // detect_board's
};

struct BoardCollection {
  std::vector<BoardView> views;
  int width = 0, height = 0;
  std::int64_t frames = 0;             // read
  std::int64_t frames_with_board = 0;  // in which the whole board was found
};

// Throws std::runtime_error naming the source when it has no frame, when its frames change
// size, or when no frame shows the whole board.
BoardCollection collect_board_views(capture::FrameSource& source, const BoardSpec& board,
                                    const BoardCollectOptions& options);
// The same from image files (any format OpenCV reads), every one with the board kept; frame
// numbers are the list's indices.
BoardCollection collect_board_views(std::span<const std::filesystem::path> images,
                                    const BoardSpec& board, const BoardCollectOptions& options);

// 8-bit gray frames as a replay:// directory: frame-0000.png ... and the timestamp sidecar
// (frame k at k / fps); returns the sidecar's path.
std::filesystem::path write_gray_clip(const std::filesystem::path& dir,
                                      std::span<const std::vector<std::uint8_t>> frames, int width,
                                      int height, double fps);

}  // namespace tilf::tracking
