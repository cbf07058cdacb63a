#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/tracking/calibration_frames.hpp>
#include <tilf/tracking/light_tracker.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace tilf::tracking {
namespace {

// One frame's detection, kept when it adds a view; false once enough views are kept.
bool add_frame(BoardCollection& c, const BoardSpec& board, const BoardCollectOptions& o,
               ViewSelector& selector, const GrayView& image, const std::string& what) {
  if (c.frames == 0) {
    c.width = image.width;
    c.height = image.height;
  } else if (image.width != c.width || image.height != c.height) {
    throw std::runtime_error(what + ": frame " + std::to_string(c.frames) + " is " +
                             std::to_string(image.width) + "x" + std::to_string(image.height) +
                             ", the first was " + std::to_string(c.width) + "x" +
                             std::to_string(c.height));
  }
  const std::int64_t index = c.frames++;
  auto corners = detect_board(board, image, o.refine_half_window);
  if (!corners) return true;
  ++c.frames_with_board;
  selector.offer({index, std::move(*corners)});
  return static_cast<int>(selector.views().size()) < o.max_views;
}

void require_board(const BoardCollection& c, const BoardSpec& board, const std::string& what) {
  if (c.frames == 0) throw std::runtime_error(what + ": no frames");
  if (c.frames_with_board > 0) return;
  throw std::runtime_error(
      "no " + board.text + " board found in any of the " + std::to_string(c.frames) +
      " frames of " + what + " (is the whole board in view, and are " + std::to_string(board.cols) +
      "x" + std::to_string(board.rows) + " its inner corners, one fewer than its squares?)");
}

}  // namespace

BoardCollection collect_board_views(capture::FrameSource& source, const BoardSpec& board,
                                    const BoardCollectOptions& o) {
  BoardCollection c;
  const std::string what = source.info().uri;
  std::vector<std::uint8_t> gray;
  std::optional<ViewSelector> selector;  // sized by the first frame
  while (o.max_frames == 0 || c.frames < o.max_frames) {
    const std::optional<capture::Frame> frame = source.next();
    if (!frame) break;
    if (!selector) selector.emplace(frame->width, frame->height, o.min_motion);
    if (!add_frame(c, board, o, *selector, gray_view(*frame, gray), what)) break;
  }
  require_board(c, board, what);
  c.views = selector->views();
  return c;
}

BoardCollection collect_board_views(std::span<const std::filesystem::path> images,
                                    const BoardSpec& board, const BoardCollectOptions& o) {
  BoardCollection c;
  std::optional<ViewSelector> selector;
  for (const auto& file : images) {
    const cv::Mat gray = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
    if (gray.empty()) throw std::runtime_error(file.string() + ": cannot read the image");
    // Photographs were chosen by their photographer: every one is kept.
    if (!selector) selector.emplace(gray.cols, gray.rows, 0.0);
    const GrayView view{gray.cols, gray.rows, static_cast<int>(gray.step), gray.data};
    if (!add_frame(c, board, o, *selector, view, file.string())) break;
  }
  require_board(c, board, images.empty() ? std::string("--images") : "the images");
  c.views = selector->views();
  return c;
}

std::filesystem::path write_gray_clip(const std::filesystem::path& dir,
                                      std::span<const std::vector<std::uint8_t>> frames, int width,
                                      int height, double fps) {
  std::filesystem::create_directories(dir);
  capture::FrameTimestamps ts;
  for (std::size_t i = 0; i < frames.size(); ++i) {
    char name[32];
    std::snprintf(name, sizeof name, "frame-%04zu.png", i);
    const cv::Mat img(height, width, CV_8UC1, const_cast<std::uint8_t*>(frames[i].data()));
    if (!cv::imwrite((dir / name).string(), img))
      throw std::runtime_error((dir / name).string() + ": cannot write the frame");
    ts.t_ns.push_back(std::llround(static_cast<double>(i) * 1e9 / fps));
  }
  const auto sidecar = dir / "timestamps.json";
  capture::write_frame_timestamps(sidecar, ts);
  return sidecar;
}

}  // namespace tilf::tracking
