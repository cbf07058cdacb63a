#include <gtest/gtest.h>
#include <tilf/tracking/calibration_board.hpp>
#include <tilf/tracking/intrinsics_calibration.hpp>

#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <filesystem>

#include "calibration_fixture.hpp"

namespace tilf::tracking {
namespace {

// OpenCV's sample chessboard photographs (Debian's opencv-doc, deploy/packages.txt) and the
// reference calibration OpenCV ships with them: made by its calibration sample from the 13
// images (there is no left10.jpg) with fx = fy (flags 2, CALIB_FIX_ASPECT_RATIO).
const std::filesystem::path kSamples = "/usr/share/doc/opencv-doc/examples/data";

struct Reference {
  double fx, fy, cx, cy, rms;
  int frames;
  std::vector<double> view_rms;  // in the order of the images
};

Reference read_reference() {
  cv::FileStorage fs((kSamples / "left_intrinsics.yml").string(), cv::FileStorage::READ);
  EXPECT_TRUE(fs.isOpened()) << "install opencv-doc (deploy/packages.txt)";
  cv::Mat k;
  fs["camera_matrix"] >> k;
  double rms = 0.0;
  int frames = 0;
  fs["avg_reprojection_error"] >> rms;
  fs["nframes"] >> frames;
  cv::Mat per_view;
  fs["per_view_reprojection_errors"] >> per_view;
  per_view.convertTo(per_view, CV_64F);
  return {k.at<double>(0, 0),
          k.at<double>(1, 1),
          k.at<double>(0, 2),
          k.at<double>(1, 2),
          rms,
          frames,
          std::vector<double>(per_view.begin<double>(), per_view.end<double>())};
}

std::vector<BoardView> sample_views(const BoardSpec& board, int refine_half_window) {
  std::vector<BoardView> views;
  for (int i = 1; i <= 14; ++i) {
    const auto file = kSamples / ((i < 10 ? "left0" : "left") + std::to_string(i) + ".jpg");
    if (!std::filesystem::exists(file)) continue;  // left10.jpg is not among the samples
    const cv::Mat gray = cv::imread(file.string(), cv::IMREAD_GRAYSCALE);
    EXPECT_FALSE(gray.empty()) << file;
    const GrayView view{gray.cols, gray.rows, static_cast<int>(gray.step), gray.data};
    auto corners = detect_board(board, view, refine_half_window);
    EXPECT_TRUE(corners) << "no board found in " << file;
    if (corners) views.push_back({i, std::move(*corners)});
  }
  return views;
}

void print_views(const IntrinsicsCalibration& cal, const Reference& ref) {
  for (std::size_t i = 0; i < cal.views.size(); ++i) {
    std::printf("  left%02d: %.3f px%s (reference %.3f)\n", static_cast<int>(cal.views[i].frame),
                cal.views[i].rms, cal.views[i].rejected ? ", rejected" : "", ref.view_rms[i]);
  }
}

TEST(IntrinsicsCalibration, OpenCvSamplePhotographsMatchTheirReferenceCalibration) {
  const Reference ref = read_reference();
  const BoardSpec board = parse_board_spec("chessboard:9x6:0.025");

  // As the reference was made (OpenCV's calibration sample): cornerSubPix's half window 11,
  // every frame kept, fx = fy.
  const std::vector<BoardView> as_sample = sample_views(board, 11);
  ASSERT_EQ(static_cast<int>(as_sample.size()), ref.frames);
  ASSERT_EQ(ref.view_rms.size(), as_sample.size());
  IntrinsicsOptions same;
  same.fix_aspect_ratio = true;
  same.outlier_factor = 0.0;
  const IntrinsicsCalibration cal = calibrate_intrinsics(board, as_sample, 640, 480, same);
  std::printf(
      "opencv samples, as the reference: fx %.2f fy %.2f cx %.2f cy %.2f rms %.4f"
      " | reference fx %.2f cx %.2f cy %.2f rms %.4f\n",
      cal.intrinsics.fx, cal.intrinsics.fy, cal.intrinsics.cx, cal.intrinsics.cy, cal.rms, ref.fx,
      ref.cx, ref.cy, ref.rms);
  print_views(cal, ref);
  EXPECT_NEAR(cal.rms, ref.rms, 0.1);
  EXPECT_NEAR(cal.intrinsics.fx / ref.fx, 1.0, 0.01);
  EXPECT_NEAR(cal.intrinsics.fy / ref.fy, 1.0, 0.01);

  // The window that size makes the reference fit left02 at 1.18 px (the others <= 0.38):
  // outlier rejection, on by default, drops exactly that frame.
  IntrinsicsOptions rejecting = same;
  rejecting.outlier_factor = IntrinsicsOptions{}.outlier_factor;
  const IntrinsicsCalibration robust = calibrate_intrinsics(board, as_sample, 640, 480, rejecting);
  std::printf("opencv samples, window 11, outliers rejected: fx %.2f rms %.4f, %d of %zu frames\n",
              robust.intrinsics.fx, robust.rms, robust.views_used, as_sample.size());
  for (const ViewResidual& v : robust.views)
    EXPECT_EQ(v.rejected, v.frame == 2) << "left" << v.frame << ": " << v.rms << " px";
  EXPECT_NEAR(robust.intrinsics.fx / ref.fx, 1.0, 0.01);

  // The defaults (window sized to the squares, fx and fy free): every corner finer, so every
  // frame is kept, the RMS halves and the focal lengths stay within 1 %.
  const std::vector<BoardView> views = sample_views(board, 0);
  const IntrinsicsCalibration def = calibrate_intrinsics(board, views, 640, 480);
  std::printf(
      "opencv samples, defaults: fx %.2f fy %.2f cx %.2f cy %.2f rms %.4f, %d of %zu "
      "frames\n",
      def.intrinsics.fx, def.intrinsics.fy, def.intrinsics.cx, def.intrinsics.cy, def.rms,
      def.views_used, views.size());
  print_views(def, ref);
  EXPECT_EQ(def.views_used, ref.frames);
  EXPECT_NEAR(def.intrinsics.fx / ref.fx, 1.0, 0.01);
  EXPECT_NEAR(def.intrinsics.fy / ref.fy, 1.0, 0.01);
  EXPECT_LT(def.rms, ref.rms);
}

TEST(IntrinsicsCalibration, SyntheticBoardRecoversTheKnownCamera) {
  const BoardSpec board = parse_board_spec("chessboard:9x6:0.04");
  // 480x360: a quarter of the rays and the corner search of 640x480 saved (the sanitizer
  // build runs this too).
  const CameraIntrinsics truth = test::synthetic_camera().scaled_to(480, 360);
  const std::vector<BoardView> views = test::synthetic_board_views(board, truth, 1.0);
  ASSERT_GE(views.size(), 25u);
  const IntrinsicsCalibration cal = calibrate_intrinsics(board, views, truth.width, truth.height);
  const CameraIntrinsics& k = cal.intrinsics;
  std::printf(
      "synthetic: fx %.3f (%.3f) fy %.3f (%.3f) cx %.3f (%.3f) cy %.3f (%.3f) k1 %.4f "
      "(%.4f) rms %.3f px over %d views\n",
      k.fx, truth.fx, k.fy, truth.fy, k.cx, truth.cx, k.cy, truth.cy, k.distortion[0],
      truth.distortion[0], cal.rms, cal.views_used);
  EXPECT_NEAR(k.fx / truth.fx, 1.0, 0.005);
  EXPECT_NEAR(k.fy / truth.fy, 1.0, 0.005);
  EXPECT_NEAR(k.cx, truth.cx, 1.0);
  EXPECT_NEAR(k.cy, truth.cy, 1.0);
  EXPECT_LT(cal.rms, 0.3);
  // The recovered lens maps points across the field the boards covered where the true lens
  // does.
  for (const glm::dvec3 p : {glm::dvec3(0.3, 0.2, 1), glm::dvec3(-0.3, 0.2, 1),
                             glm::dvec3(0.3, -0.2, 1), glm::dvec3(-0.3, -0.2, 1)})
    EXPECT_LT(glm::length(project(k, p) - project(truth, p)), 1.0);

  // One view with a misdetected row of corners (3 px off) is rejected, and the calibration
  // stays as good.
  std::vector<BoardView> spoiled = views;
  for (int c = 0; c < board.cols; ++c)
    spoiled[3].corners[static_cast<std::size_t>(2 * board.cols + c)].y += 3.0;
  const IntrinsicsCalibration robust =
      calibrate_intrinsics(board, spoiled, truth.width, truth.height);
  for (const ViewResidual& v : robust.views)
    EXPECT_EQ(v.rejected, v.frame == spoiled[3].frame) << "frame " << v.frame << " " << v.rms;
  EXPECT_NEAR(robust.intrinsics.fx / truth.fx, 1.0, 0.005);
  EXPECT_NEAR(robust.intrinsics.cx, truth.cx, 1.0);

  // The fisheye model on request (cv::fisheye): it cannot match this lens exactly, but its fit
  // is close and its centre the same.
  IntrinsicsOptions fisheye;
  fisheye.model = LensModel::Fisheye;
  const IntrinsicsCalibration fish =
      calibrate_intrinsics(board, views, truth.width, truth.height, fisheye);
  std::printf("fisheye model: fx %.2f fy %.2f cx %.2f cy %.2f rms %.3f px\n", fish.intrinsics.fx,
              fish.intrinsics.fy, fish.intrinsics.cx, fish.intrinsics.cy, fish.rms);
  EXPECT_EQ(fish.model, LensModel::Fisheye);
  EXPECT_LT(fish.rms, 1.0);
  EXPECT_NEAR(fish.intrinsics.cx, truth.cx, 2.0);
  EXPECT_NEAR(fish.intrinsics.cy, truth.cy, 2.0);
  EXPECT_EQ(fish.intrinsics.distortion[4], 0.0);
}

TEST(IntrinsicsCalibration, TooFewViewsSaysHowManyAreMissing) {
  const BoardSpec board = parse_board_spec("chessboard:9x6:0.04");
  const std::vector<BoardView> views =
      test::synthetic_board_views(board, test::synthetic_camera(), 0.5, 2);
  ASSERT_EQ(views.size(), 2u);
  try {
    calibrate_intrinsics(board, views, 640, 480);
    FAIL() << "calibrated from 2 views";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("too few board views: 2 usable, need at least 4"),
              std::string::npos)
        << e.what();
  }
}

TEST(CalibrationBoard, SpecErrorsNameThePart) {
  const BoardSpec b = parse_board_spec("chessboard:9x6:0.025");
  EXPECT_EQ(b.cols, 9);
  EXPECT_EQ(b.rows, 6);
  EXPECT_DOUBLE_EQ(b.square, 0.025);
  EXPECT_EQ(b.object_points()[10], glm::dvec3(0.025, 0.025, 0.0));
  const std::pair<const char*, const char*> bad[] = {
      {"chessboard:9x1:0.025", "rows must be in [2, 100]"},
      {"chessboard:9:0.025", "COLSxROWS"},
      {"chessboard:9x6", "missing the square size"},
      {"chessboard:9x6:-1", "square size '-1'"},
      {"chessboard:axb:0.02", "columns 'a' is not an integer"},
      {"charuco:5x7:0.04:0.03", "charuco boards are not supported yet"},
      {"dots:4x11:0.02", "unknown board kind 'dots'"}};
  for (const auto& [text, why] : bad) {
    try {
      parse_board_spec(text);
      ADD_FAILURE() << text << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(why), std::string::npos) << e.what();
    }
  }
}

TEST(CalibrationBoard, NoBoardInAnEmptyOrPartialView) {
  const BoardSpec board = parse_board_spec("chessboard:9x6:0.04");
  const std::vector<std::uint8_t> grey(640 * 480, 128);
  EXPECT_FALSE(detect_board(board, GrayView{640, 480, 640, grey.data()}));
  // The board pushed half out of the image: not found (partial boards are no views). A small
  // image: a failed search is the slow case of OpenCV's detector.
  PlanarTarget target = chessboard_target(board);
  const CameraPose pose = CameraPose::look_at(Vec3(0, 0, -0.6), Vec3(0), Vec3(0, -1, 0));
  const CameraIntrinsics small = test::synthetic_camera().scaled_to(320, 240);
  const auto whole = render_targets(small, pose, {&target, 1});
  EXPECT_TRUE(detect_board(board, GrayView{320, 240, 320, whole.data()}));
  target.origin = {0.25, 0.0, 0.0};
  const auto half = render_targets(small, pose, {&target, 1});
  EXPECT_FALSE(detect_board(board, GrayView{320, 240, 320, half.data()}));
}

TEST(ViewSelector, KeepsOnlyViewsThatMoved) {
  ViewSelector sel(640, 480, 0.03);  // 24 px
  const BoardView a{0, {{100, 100}, {200, 100}}};
  BoardView b = a;
  b.frame = 1;
  b.corners[0].x += 5;  // mean motion 2.5 px: a duplicate
  BoardView c = a;
  c.frame = 2;
  for (auto& p : c.corners)
    p += glm::dvec2(30, 0);
  EXPECT_TRUE(sel.offer(a));
  EXPECT_FALSE(sel.offer(b));
  EXPECT_TRUE(sel.offer(c));
  EXPECT_EQ(sel.views().size(), 2u);
}

}  // namespace
}  // namespace tilf::tracking
