// Real probe capture from files: the sensor model, exposure times, response recovery, merge
// and alignment of the committed bracket, and every bad input a user meets. The end-to-end
// accuracy against path-traced truth is probe_capture_accuracy_test.cpp (Release only).
#include <gtest/gtest.h>
#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/hdr_file.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_mapping.hpp>
#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/render/image_io.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <numbers>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

const fs::path kBracketData = fs::path(TILF_SOURCE_DIR) / "tests/data/probe_bracket";

fs::path probe_temp_dir(const std::string& name) {
  const fs::path d = fs::path(testing::TempDir()) / ("probe_capture_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

TEST(SensorModel, ResponseAndItsInverseAgree) {
  const SensorModel m;
  for (double x = 0.01; x <= 1.0; x += 0.07)
    EXPECT_NEAR(inverse_sensor_response(m, sensor_response(m, x)), x, 1e-9 * (1 + x));
  EXPECT_LT(sensor_response(m, 0.25), 0.75);  // nonlinear, increasing
  EXPECT_GT(sensor_response(m, 0.5), sensor_response(m, 0.25));
}

TEST(ExposureTimes, FractionsDecimalsAndErrors) {
  EXPECT_DOUBLE_EQ(parse_exposure_time("1/250", "t"), 1.0 / 250.0);
  EXPECT_DOUBLE_EQ(parse_exposure_time("0.5", "t"), 0.5);
  for (const char* bad : {"", "0", "-1/60", "1/0", "abc", "1/60s", "nan"})
    EXPECT_THROW(parse_exposure_time(bad, "t"), std::invalid_argument) << bad;
  try {
    bracket_from_lists({"a.png", "b.png"}, {"1/60"});
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("1 times for 2 images"), std::string::npos);
  }
}

// The committed bracket (tests/data/probe_bracket, README there): files the generator of this
// run did not write. The recovered curve against the simulated camera's true one.
TEST(CommittedBracket, DebevecRecoversTheSimulatedResponse) {
  const Bracket b = read_bracket_sidecar(kBracketData / "bracket.json");
  ASSERT_EQ(b.frames.size(), 5u);
  const CameraResponse truth = read_camera_response(kBracketData / "camera-response.json");
  const CameraResponse got = calibrate_response(b, ResponseMethod::Debevec);
  ASSERT_EQ(got.levels(), 256);
  // Known up to a scale: both normalised at mid grey (level 128), green channel's.
  const float k = truth.inverse[128].g / got.inverse[128].g;
  const auto worst_over = [&](int lo, int hi) {
    double worst = 0.0;
    for (int z = lo; z <= hi; ++z)
      for (int c = 0; c < 3; ++c)
        worst = std::max(worst, std::abs(k * got.inverse[z][c] / truth.inverse[z][c] - 1.0));
    return worst;
  };
  const double worst = worst_over(32, 240);  // the unclipped range, past the toe
  const double toe = worst_over(8, 31);      // where photon and read noise rule
  std::printf(
      "response: max relative error over levels 32..240 = %.3f, over 8..31 = %.3f; fit spread "
      "median %.3f, p95 %.3f\n",
      worst, toe, got.fit.median_spread, got.fit.p95_spread);
  // Measured 0.038 (0.064 with equal-noise weights, degree 5 and no toe); OpenCV's Debevec
  // (120 samples, lambda 50) gave 0.18. The toe: 0.33 (9.5, a level 10 at 5x its exposure,
  // when the noise-ruled levels set it).
  EXPECT_LT(worst, 0.06);
  EXPECT_LT(toe, 0.5);
  EXPECT_GT(got.fit.pixels, 100);
}

TEST(CommittedBracket, MergesWithItsResponseOverTheWholeDynamicRange) {
  const Bracket b = read_bracket_sidecar(kBracketData / "bracket.json");
  const HdrImage hdr =
      merge_bracket(b, read_camera_response(kBracketData / "camera-response.json"));
  EXPECT_EQ(hdr.image.width, 128);
  ASSERT_EQ(hdr.report.frames.size(), 5u);
  // The longest frame is clipped nearly everywhere, the shortest almost nowhere; the panels'
  // reflections span more than 8 stops above the darkest wall.
  EXPECT_GT(hdr.report.frames.back().clipped, 0.5);
  EXPECT_LT(hdr.report.frames.front().clipped, 0.01);
  EXPECT_GT(hdr.report.dynamic_range_stops, 8.0);
}

// ---- bad input: clear errors naming the file, nothing written ----

std::string probe_error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ProbeCaptureErrors, BracketsOfDifferentSizes) {
  const fs::path d = probe_temp_dir("sizes");
  cv::imwrite((d / "a.png").string(), cv::Mat(16, 16, CV_8UC3, cv::Scalar(100, 100, 100)));
  cv::imwrite((d / "b.png").string(), cv::Mat(20, 16, CV_8UC3, cv::Scalar(100, 100, 100)));
  const Bracket b =
      bracket_from_lists({(d / "a.png").string(), (d / "b.png").string()}, {"1/60", "1/15"});
  const std::string e = probe_error_of([&] { merge_bracket(b, std::nullopt); });
  EXPECT_NE(e.find("b.png: 16x20 but"), std::string::npos) << e;
}

TEST(ProbeCaptureErrors, OneExposureOnlyAndMissingTimes) {
  const fs::path d = probe_temp_dir("one");
  cv::imwrite((d / "a.png").string(), cv::Mat(16, 16, CV_8UC3, cv::Scalar(100, 100, 100)));
  const std::string one = probe_error_of(
      [&] { merge_bracket(bracket_from_lists({(d / "a.png").string()}, {"1/60"}), std::nullopt); });
  EXPECT_NE(one.find("at least two exposures"), std::string::npos) << one;
  EXPECT_NE(one.find("a.png"), std::string::npos) << one;
  std::ofstream(d / "bracket.json")
      << R"({"format": "tilf-bracket", "version": 1, "frames": [{"file": "a.png"}]})";
  const std::string missing = probe_error_of([&] { read_bracket_sidecar(d / "bracket.json"); });
  EXPECT_NE(missing.find("bracket.json: frames[0].exposure_time: missing"), std::string::npos)
      << missing;
  const std::string unreadable = probe_error_of([&] {
    merge_bracket(
        bracket_from_lists({(d / "a.png").string(), (d / "nope.png").string()}, {"1/60", "1/15"}),
        std::nullopt);
  });
  EXPECT_NE(unreadable.find("nope.png: cannot read"), std::string::npos) << unreadable;
}

TEST(ProbeCaptureErrors, BallNotFoundAndAMappingThatDoesNotFit) {
  const Image flat(64, 64, Rgb(0.5f));
  const std::string none = probe_error_of([&] { detect_ball(flat, "flat.exr"); });
  EXPECT_NE(none.find("flat.exr: no mirror ball found"), std::string::npos) << none;
  UnwrapSpec spec;
  spec.width = 32;
  spec.height = 16;
  spec.circle = PixelCircle{32, 32, 40};
  const std::string big = probe_error_of([&] { unwrap_probe(flat, spec, "flat.exr"); });
  EXPECT_NE(big.find("flat.exr: the ball"), std::string::npos) << big;
  EXPECT_NE(big.find("does not fit inside the 64x64 image"), std::string::npos) << big;
  spec.width = 30;
  const std::string res = probe_error_of([&] { unwrap_probe(flat, spec, "flat.exr"); });
  EXPECT_NE(res.find("W = 2 H"), std::string::npos) << res;
}

// The resolved angle is where the ball's own mapping spaces photo pixels half a probe pixel
// apart: measured here by differentiating mirror_ball_point, not from the closed form.
TEST(MirrorBallResolution, IsWhereTheMappingSpacesPhotoPixelsHalfAProbePixelApart) {
  const ViewFrame v = ViewFrame::from({0.0f, 0.0f, -1.0f}, {0.0f, 1.0f, 0.0f}, "test");
  const int width = 64;
  const double r = 86.4;  // a 192-pixel photograph of a ball filling 90 % of it
  // Photo pixels per radian of room direction, radially, at theta from the way back to the
  // camera.
  const auto pixels_per_radian = [&](double theta) {
    const auto dir = [&](double t) {
      return Vec3(static_cast<float>(std::sin(t)), 0.0f, static_cast<float>(std::cos(t)));
    };
    const double h = 1e-3;
    const Vec2 a = *mirror_ball_point(v, dir(theta - h)), b = *mirror_ball_point(v, dir(theta + h));
    return r * glm::length(b - a) / (2.0 * h);
  };
  const double resolved = mirror_ball_resolved_deg(r, width);
  EXPECT_NEAR(resolved, 123.7, 0.1);
  const double half_probe_pixel = std::numbers::pi / width;
  EXPECT_NEAR(1.0 / pixels_per_radian(resolved * std::numbers::pi / 180.0), half_probe_pixel,
              1e-3 * half_probe_pixel);
  EXPECT_LT(1.0 / pixels_per_radian((resolved - 20.0) * std::numbers::pi / 180.0),
            half_probe_pixel);
  EXPECT_GT(1.0 / pixels_per_radian((resolved + 20.0) * std::numbers::pi / 180.0),
            half_probe_pixel);
  EXPECT_NEAR(mirror_ball_resolved_deg(mirror_ball_radius_needed(150.0, width), width), 150.0,
              1e-9);
  EXPECT_EQ(mirror_ball_resolved_deg(10.0, width), 0.0);  // not even the centre
}

TEST(MirrorBallResolution, AnUndersampledBallIsReportedWithTheRadiusThatWouldDo) {
  UnwrapSpec spec;
  spec.width = 64;
  spec.height = 32;
  const Image small(192, 192, Rgb(0.5f));
  spec.circle = PixelCircle{96, 96, 86.4f};
  const std::string w = resolution_warning(unwrap_probe(small, spec, "small.exr"), "small.exr");
  EXPECT_NE(w.find("small.exr: a ball of radius 86 px resolves a 64x32 probe only to 124°"),
            std::string::npos)
      << w;
  EXPECT_NE(w.find("its valid field reaches 150°"), std::string::npos) << w;
  EXPECT_NE(w.find("at least 158 px"), std::string::npos) << w;
  const Image large(384, 384, Rgb(0.5f));
  spec.circle = PixelCircle{192, 192, 172.8f};
  EXPECT_EQ(resolution_warning(unwrap_probe(large, spec, "large.exr"), "large.exr"), "");
  // A wider blind spot is a smaller field: the small ball does for it.
  spec.circle = PixelCircle{96, 96, 86.4f};
  spec.blind_spot_deg = 60.0f;
  EXPECT_EQ(resolution_warning(unwrap_probe(small, spec, "small.exr"), "small.exr"), "");
}

TEST(ProbeCaptureErrors, UnreadableHdrNamesTheFile) {
  const fs::path d = probe_temp_dir("hdr");
  std::ofstream(d / "broken.hdr") << "#?RADIANCE\nnot really\n";
  const std::string e = probe_error_of([&] { read_hdr_file(d / "broken.hdr"); });
  EXPECT_NE(e.find("broken.hdr: cannot read"), std::string::npos) << e;
  // A real one reads back as written (RGBE keeps about 1 % precision).
  cv::Mat m(8, 16, CV_32FC3, cv::Scalar(0.25, 0.5, 4.0));
  ASSERT_TRUE(cv::imwrite((d / "ok.hdr").string(), m));
  const Image img = read_hdr_file(d / "ok.hdr");
  EXPECT_EQ(img.width, 16);
  EXPECT_NEAR(img.at(3, 3).r, 4.0f, 0.05f);  // BGR in OpenCV, RGB here
  EXPECT_NEAR(img.at(3, 3).b, 0.25f, 0.01f);
}

TEST(ProbeCaptureErrors, AFailedWriteLeavesNoFile) {
  const fs::path d = probe_temp_dir("atomic");
  const fs::path target = d / "probe.exr";
  EXPECT_THROW(write_atomically(target,
                                [](const fs::path& tmp) {
                                  std::ofstream(tmp) << "half";
                                  throw std::runtime_error("disk full");
                                }),
               std::runtime_error);
  EXPECT_TRUE(fs::is_empty(d));
  write_probe_mask(d / "m.mask.png", {1, 0, 1, 1, 0, 0, 1, 0}, 4, 2);
  EXPECT_EQ(read_probe_mask(d / "m.mask.png", 4, 2),
            (std::vector<std::uint8_t>{1, 0, 1, 1, 0, 0, 1, 0}));
  const std::string e = probe_error_of([&] { read_probe_mask(d / "m.mask.png", 8, 4); });
  EXPECT_NE(e.find("m.mask.png: mask is 4x2"), std::string::npos) << e;
}

}  // namespace
}  // namespace tilf::capture

namespace tilf::capture {
namespace {

// Frames of the committed bracket moved by a few pixels (a hand-held bracket) are moved back.
TEST(CommittedBracket, AlignmentUndoesAShakenBracket) {
  const Bracket b = read_bracket_sidecar(kBracketData / "bracket.json");
  const fs::path d = probe_temp_dir("shaken");
  Bracket shaken = b;
  const std::vector<cv::Point> moves = {{0, 0}, {3, -2}, {0, 0}, {-2, 1}, {0, 0}};
  for (std::size_t i = 0; i < b.frames.size(); ++i) {
    const cv::Mat m = cv::imread(b.frames[i].file.string());
    cv::Mat moved = cv::Mat::zeros(m.size(), m.type());
    const cv::Rect src(std::max(0, -moves[i].x), std::max(0, -moves[i].y),
                       m.cols - std::abs(moves[i].x), m.rows - std::abs(moves[i].y));
    m(src).copyTo(
        moved(cv::Rect(std::max(0, moves[i].x), std::max(0, moves[i].y), src.width, src.height)));
    shaken.frames[i].file = d / b.frames[i].file.filename();
    ASSERT_TRUE(cv::imwrite(shaken.frames[i].file.string(), moved));
  }
  MergeOptions o;
  o.align = true;
  const HdrImage hdr =
      merge_bracket(shaken, read_camera_response(kBracketData / "camera-response.json"), o);
  for (std::size_t i = 0; i < moves.size(); ++i) {
    if (!hdr.report.frames[i].aligned) continue;  // the all-clipped longest frame
    EXPECT_EQ(hdr.report.frames[i].shift_x, -moves[i].x) << i;
    EXPECT_EQ(hdr.report.frames[i].shift_y, -moves[i].y) << i;
  }
  EXPECT_TRUE(hdr.report.frames[1].aligned);
  EXPECT_TRUE(hdr.report.frames[3].aligned);
}

}  // namespace
}  // namespace tilf::capture

namespace tilf::capture {
namespace {

// OpenCV's fisheye model with no distortion and f = r / (fov / 2) is the equidistant image
// circle of radius r: both unwraps of one photograph agree; a distortion term moves them apart.
TEST(FisheyeIntrinsics, UndistortedModelIsTheEquidistantCircle) {
  Image photo(96, 96);
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x)
      photo.at(x, y) = Rgb(1.0f + 0.01f * x, 1.0f + 0.02f * y, 2.0f + std::sin(0.1f * (x + y)));
  UnwrapSpec circle;
  circle.mapping = ProbeMapping::Fisheye;
  circle.view_dir = Vec3(0, 1, 0);
  circle.up = Vec3(0, 0, -1);
  circle.fisheye_fov_deg = 180.0f;
  circle.width = 32;
  circle.height = 16;
  circle.circle = PixelCircle{48.0f, 48.0f, 46.0f};
  UnwrapSpec model = circle;
  model.circle.reset();
  const double f = 46.0 / (0.5 * kPi);
  model.intrinsics = FisheyeIntrinsics{f, f, 47.5, 47.5, {0.0, 0.0, 0.0, 0.0}};
  const UnwrappedProbe a = unwrap_probe(photo, circle, "circle");
  const UnwrappedProbe b = unwrap_probe(photo, model, "model");
  EXPECT_NEAR(a.valid_fraction, b.valid_fraction, 0.01);
  EXPECT_GT(b.valid_fraction, 0.45);
  double worst = 0.0;
  for (std::size_t p = 0; p < a.image.size(); ++p) {
    if (a.valid[p] == 0 || b.valid[p] == 0) continue;
    for (int c = 0; c < 3; ++c)
      worst = std::max(worst,
                       static_cast<double>(std::abs(a.image.pixels[p][c] - b.image.pixels[p][c])));
  }
  EXPECT_LT(worst, 1e-3);
  model.intrinsics->d = {0.05, 0.0, 0.0, 0.0};
  const UnwrappedProbe c = unwrap_probe(photo, model, "model");
  double moved = 0.0;
  for (std::size_t p = 0; p < a.image.size(); ++p)
    if (a.valid[p] != 0 && c.valid[p] != 0)
      moved =
          std::max(moved, static_cast<double>(std::abs(a.image.pixels[p].g - c.image.pixels[p].g)));
  EXPECT_GT(moved, 0.01);
}

TEST(FisheyeIntrinsics, BadFilesNameTheField) {
  const fs::path d = probe_temp_dir("intrinsics");
  const auto error_for = [&](const std::string& text) {
    std::ofstream(d / "camera.json") << text;
    return probe_error_of([&] { read_fisheye_intrinsics(d / "camera.json"); });
  };
  const std::string good = error_for(R"({"K": [[300, 0, 320], [0, 300, 240], [0, 0, 1]],
                                        "D": [0.01, -0.002, 0, 0]})");
  EXPECT_EQ(good, "(no error)");
  EXPECT_NE(error_for(R"({"D": [0, 0, 0, 0]})").find("camera.json: K: missing"), std::string::npos);
  EXPECT_NE(error_for(R"({"K": [[300, 0, 320], [0, "a", 240], [0, 0, 1]], "D": [0, 0, 0, 0]})")
                .find("camera.json: K[1][1]: must be a number"),
            std::string::npos);
  EXPECT_NE(error_for(R"({"K": [[300, 0, 320], [0, 300, 240], [0, 0, 1]], "D": [0, 0]})")
                .find("D: expected the 4 fisheye coefficients"),
            std::string::npos);
  EXPECT_NE(probe_error_of([&] {
              read_fisheye_intrinsics(d / "missing.json");
            }).find("missing.json: cannot open"),
            std::string::npos);
}

}  // namespace
}  // namespace tilf::capture
