#include <tilf/tracking/calibration_board.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace tilf::tracking {
namespace {

[[noreturn]] void bad_board(const std::string& text, const std::string& why) {
  throw std::invalid_argument("--board '" + text + "': " + why +
                              " (expected chessboard:COLSxROWS:SQUARE, e.g. chessboard:9x6:0.025)");
}

int parse_count(const std::string& text, std::string_view part, const char* what) {
  int v = 0;
  const auto [end, ec] = std::from_chars(part.data(), part.data() + part.size(), v);
  if (ec != std::errc{} || end != part.data() + part.size())
    bad_board(text, std::string(what) + " '" + std::string(part) + "' is not an integer");
  if (v < 2 || v > 100) bad_board(text, std::string(what) + " must be in [2, 100]");
  return v;
}

// Corners are sharp only to about a third of the square: cornerSubPix's window must not
// reach the neighbouring corners (OpenCV's sample uses 11 px for its 30 px squares).
int refine_window(const std::vector<cv::Point2f>& corners, int cols) {
  double spacing = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i + 1 < corners.size(); ++i) {
    if (static_cast<int>((i + 1) % cols) == 0) continue;  // the next corner starts a new row
    spacing = std::min(spacing, static_cast<double>(cv::norm(corners[i + 1] - corners[i])));
  }
  return std::clamp(static_cast<int>(0.4 * spacing), 2, 11);
}

}  // namespace

std::vector<glm::dvec3> BoardSpec::object_points() const {
  std::vector<glm::dvec3> out;
  out.reserve(static_cast<std::size_t>(corner_count()));
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < cols; ++c)
      out.emplace_back(c * square, r * square, 0.0);
  }
  return out;
}

BoardSpec parse_board_spec(const std::string& text) {
  const auto colon = text.find(':');
  const std::string kind = text.substr(0, colon);
  if (kind == "charuco" || kind == "aprilgrid")
    bad_board(text, kind + " boards are not supported yet; print a chessboard");
  if (kind != "chessboard") bad_board(text, "unknown board kind '" + kind + "'");
  if (colon == std::string::npos) bad_board(text, "missing the corner counts");
  const auto colon2 = text.find(':', colon + 1);
  if (colon2 == std::string::npos) bad_board(text, "missing the square size");
  const std::string_view dims(text.data() + colon + 1, colon2 - colon - 1);
  const auto x = dims.find('x');
  if (x == std::string_view::npos) bad_board(text, "corner counts must be COLSxROWS");
  BoardSpec b;
  b.text = text;
  b.cols = parse_count(text, dims.substr(0, x), "columns");
  b.rows = parse_count(text, dims.substr(x + 1), "rows");
  const std::string sq = text.substr(colon2 + 1);
  std::size_t used = 0;
  try {
    b.square = std::stod(sq, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used == 0 || used != sq.size() || !std::isfinite(b.square) || !(b.square > 0.0))
    bad_board(text, "square size '" + sq + "' must be a positive number of metres");
  return b;
}

std::optional<std::vector<glm::dvec2>> detect_board(const BoardSpec& board, const GrayView& image,
                                                    int refine_half_window) {
  const cv::Mat gray(image.height, image.width, CV_8UC1, const_cast<std::uint8_t*>(image.data),
                     static_cast<std::size_t>(image.stride));
  std::vector<cv::Point2f> corners;
  const cv::Size pattern(board.cols, board.rows);
  // The flags of OpenCV's calibration sample (the sample images' reference calibration).
  const int flags =
      cv::CALIB_CB_ADAPTIVE_THRESH | cv::CALIB_CB_NORMALIZE_IMAGE | cv::CALIB_CB_FAST_CHECK;
  // The search's cost grows steeply with the image (seconds per failed 1280x720 frame):
  // search a half-size copy first, then refine at full size; the full image only when that
  // fails (a small or steep board) and the image is small enough for it to be quick.
  bool found = false;
  if (image.width >= 640) {
    cv::Mat half;
    cv::resize(gray, half, cv::Size(gray.cols / 2, gray.rows / 2), 0, 0, cv::INTER_AREA);
    found = cv::findChessboardCorners(half, pattern, corners, flags);
    for (cv::Point2f& c : corners)  // pixel centres at integers at both sizes
      c = (c + cv::Point2f(0.5f, 0.5f)) * 2.0f - cv::Point2f(0.5f, 0.5f);
  }
  if (!found && (image.width >= 1000 || !cv::findChessboardCorners(gray, pattern, corners, flags)))
    return std::nullopt;
  const int win = refine_half_window > 0 ? refine_half_window : refine_window(corners, board.cols);
  cv::cornerSubPix(gray, corners, cv::Size(win, win), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 1e-4));
  std::vector<glm::dvec2> out;
  out.reserve(corners.size());
  for (const auto& c : corners)
    out.emplace_back(c.x, c.y);
  return out;
}

}  // namespace tilf::tracking
