// Real probe capture on the camera simulator: response recovery, HDR merge and unwrap against
// the probe path-traced directly at the ball's centre, and every bad input a user meets.
#include <gtest/gtest.h>
#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/hdr_file.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/latlong.hpp>
#include <tilf/render/scene_loader.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

const fs::path kBracketData = fs::path(TILF_SOURCE_DIR) / "tests/data/probe_bracket";
const Vec3 kBall(0.3f, 1.0f, 0.2f);   // in the studio's capture region
constexpr float kReflectance = 0.7f;  // a chrome ball's; its rim shows against the room

fs::path probe_temp_dir(const std::string& name) {
  const fs::path d = fs::path(testing::TempDir()) / ("probe_capture_" + name);
  fs::remove_all(d);
  fs::create_directories(d);
  return d;
}

// Relative L1 over valid pixels, solid-angle weighted: sum |a - b| / sum |b|.
double probe_relative_l1(const Image& a, const Image& b, const std::vector<std::uint8_t>& valid) {
  double num = 0.0, den = 0.0;
  for (int y = 0; y < b.height; ++y) {
    const double sa = latlong_pixel_solid_angle(y, b.width, b.height);
    for (int x = 0; x < b.width; ++x) {
      const std::size_t p = static_cast<std::size_t>(y) * b.width + x;
      if (!valid.empty() && valid[p] == 0) continue;
      for (int c = 0; c < 3; ++c) {
        num += sa * std::abs(a.pixels[p][c] - b.pixels[p][c]);
        den += sa * std::abs(b.pixels[p][c]);
      }
    }
  }
  return num / den;
}

// The least-squares scale s minimising |s a - b| over valid pixels: a recovered response is
// known only up to one factor.
float probe_fit_scale(const Image& a, const Image& b, const std::vector<std::uint8_t>& valid) {
  double ab = 0.0, aa = 0.0;
  for (std::size_t p = 0; p < a.size(); ++p) {
    if (valid[p] == 0) continue;
    for (int c = 0; c < 3; ++c) {
      ab += static_cast<double>(a.pixels[p][c]) * b.pixels[p][c];
      aa += static_cast<double>(a.pixels[p][c]) * a.pixels[p][c];
    }
  }
  return static_cast<float>(ab / aa);
}

Image probe_scaled(Image img, float s) {
  for (Rgb& c : img.pixels)
    c *= s;
  return img;
}

// One studio render shared by the suite: photographs of a ball from two directions, a fisheye,
// and the truth probe (two seeds, for the noise floor).
class ProbeCapture : public testing::Test {
 protected:
  struct Room {
    EmbreeDevice device;
    RenderScene scene;
    BlackIncidentLight black;
    PathTracer tracer;
    Room() : scene(device, studio_without_spot()), tracer(scene, black) {}
    // The spot's 5 cm bulb (radiance ~3800) is a fraction of a pixel of a 128-pixel ball and of
    // the 64x32 truth: its share of the L1 sum would be sampling noise, not capture error.
    static Scene studio_without_spot() {
      Scene sc = load_scene(fs::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
      std::erase_if(sc.lights, [](const Light& l) { return l.id == "spot"; });
      return sc;
    }
  };
  struct Shared {
    Room room;
    MirrorBallShot front, side;
    Image front_radiance, side_radiance, fisheye_radiance;
    Image truth, truth_other_seed;
  };
  static inline std::unique_ptr<Shared> shared_;

  static void SetUpTestSuite() {
    shared_ = std::make_unique<Shared>();
    Shared& s = *shared_;
    s.front.centre = kBall;
    s.front.view_dir = Vec3(0, 0, -1);
    s.front.size = 192;
    // A 5 cm ball: its surface is 2.5 cm off the probe point, a parallax of under 1 degree
    // on the ceiling panels (a 10 cm ball doubles it, and the panels' sharp edges turn it into
    // about 3 % more relative L1).
    s.front.radius = 0.025f;
    s.front.spp = 16;
    s.front.reflectance = kReflectance;
    s.side = s.front;
    s.side.view_dir = Vec3(-1, 0, 0);
    s.side.seed = 2;
    s.front_radiance = render_mirror_ball(s.room.tracer, s.front);
    s.side_radiance = render_mirror_ball(s.room.tracer, s.side);
    FisheyeShot fe;
    fe.position = kBall;
    fe.view_dir = Vec3(0, 1, 0);
    fe.up = Vec3(0, 0, -1);
    fe.size = 128;
    fe.spp = 16;
    s.fisheye_radiance = render_fisheye(s.room.tracer, fe);
    ProbeSettings ps{64, 32, 256, 1};
    s.truth = render_probe(s.room.tracer, kBall, ps);
    ps.seed = 2;
    s.truth_other_seed = render_probe(s.room.tracer, kBall, ps);
  }
  static void TearDownTestSuite() { shared_.reset(); }

  static Bracket bracket_of(const Image& radiance, const std::string& name,
                            std::uint64_t seed = 7) {
    const SensorModel m;
    const auto times = bracket_times(metered_exposure(radiance, m), {-4, -2, 0, 2, 4});
    return write_simulated_bracket(radiance, times, m, seed, probe_temp_dir(name), "photo");
  }
  static double noise_floor() {
    return probe_relative_l1(shared_->truth_other_seed, shared_->truth, {});
  }
};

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
  double worst = 0.0;
  for (int z = 32; z <= 240; ++z)  // the unclipped range, past the toe where noise rules
    for (int c = 0; c < 3; ++c)
      worst = std::max(worst, std::abs(k * got.inverse[z][c] / truth.inverse[z][c] - 1.0));
  std::printf(
      "response: max relative error over levels 32..240 = %.3f; fit spread median "
      "%.3f, p95 %.3f\n",
      worst, got.fit.median_spread, got.fit.p95_spread);
  // Measured 0.064, at the toe (level 32); within 3 % over 40..248.
  // OpenCV's Debevec (120 samples, lambda 50) gave 0.18.
  EXPECT_LT(worst, 0.10);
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

TEST_F(ProbeCapture, MergeWithTheTrueResponseIsAbsolute) {
  const Shared& s = *shared_;
  const SensorModel m;
  const HdrImage hdr =
      merge_bracket(bracket_of(s.front_radiance, "absolute"), simulated_response(m));
  // Inside the ball, vignetting (at most 8 % at the corners) aside.
  const PixelCircle c = ball_circle(s.front);
  double num = 0.0, den = 0.0;
  for (int y = 0; y < hdr.image.height; ++y)
    for (int x = 0; x < hdr.image.width; ++x) {
      if (std::hypot(x + 0.5f - c.cx, y + 0.5f - c.cy) > 0.5f * c.r) continue;
      num += std::abs(luminance(hdr.image.at(x, y)) - luminance(s.front_radiance.at(x, y)));
      den += luminance(s.front_radiance.at(x, y));
    }
  std::printf("merge with the true response: relative L1 in the ball's centre %.4f\n", num / den);
  EXPECT_LT(num / den, 0.03);
}

TEST_F(ProbeCapture, DetectsTheBallToAPixel) {
  const Shared& s = *shared_;
  const HdrImage hdr =
      merge_bracket(bracket_of(s.front_radiance, "detect"), simulated_response(SensorModel{}));
  const PixelCircle truth = ball_circle(s.front);
  const PixelCircle got = detect_ball(hdr.image, "photo");
  std::printf("ball: detected (%.2f, %.2f) r %.2f, true (%.2f, %.2f) r %.2f\n", got.cx, got.cy,
              got.r, truth.cx, truth.cy, truth.r);
  // Measured: within 0.1 px (the rim-step fit; the edge-point fit alone was 0.7 px off in y,
  // where the table below the ball leaves its lower rim without contrast).
  EXPECT_NEAR(got.cx, truth.cx, 0.25);
  EXPECT_NEAR(got.cy, truth.cy, 0.25);
  EXPECT_NEAR(got.r, truth.r, 0.25);
}

// End to end: photographs -> response -> merge -> unwrap, against the probe rendered at the
// ball's centre. The recovered response fixes radiance only up to one scale, fitted here.
TEST_F(ProbeCapture, MirrorBallProbeMatchesTheDirectRender) {
  const Shared& s = *shared_;
  const Bracket b = bracket_of(s.front_radiance, "e2e");
  const HdrImage hdr = merge_bracket(b, calibrate_response(b, ResponseMethod::Debevec));
  const HdrImage hdr_true = merge_bracket(b, simulated_response(SensorModel{}));
  UnwrapSpec spec;
  spec.view_dir = s.front.view_dir;
  spec.reflectance = kReflectance;
  spec.ball_distance = s.front.distance / s.front.radius;
  spec.width = 64;
  spec.height = 32;
  UnwrapSpec given_spec = spec;
  given_spec.circle = ball_circle(s.front);
  const UnwrappedProbe given = unwrap_probe(hdr.image, given_spec, "photo");
  const UnwrappedProbe absolute = unwrap_probe(hdr_true.image, given_spec, "photo");
  const double err_absolute = probe_relative_l1(absolute.image, s.truth, absolute.valid);
  const UnwrappedProbe detected = unwrap_probe(hdr.image, spec, "photo");
  const float k = probe_fit_scale(given.image, s.truth, given.valid);
  const double err = probe_relative_l1(probe_scaled(given.image, k), s.truth, given.valid);
  const double err_detected = probe_relative_l1(
      probe_scaled(detected.image, probe_fit_scale(detected.image, s.truth, detected.valid)),
      s.truth, detected.valid);
  std::printf(
      "mirror ball: relative L1 %.4f (true response, absolute), %.4f (recovered "
      "response, scale fitted), %.4f (recovered response, ball detected), noise floor "
      "%.4f, valid %.3f of the sphere\n",
      err_absolute, err, err_detected, noise_floor(), given.valid_fraction);
  // Measured 0.074, 0.069 and 0.059 beside a noise floor of 0.033: the panels' sharp edges make
  // the probe sensitive to a fraction of a pixel of ball position (0.25 px costs about 4 %).
  EXPECT_GT(given.valid_fraction, 0.85);
  EXPECT_LT(err_absolute, 0.10);
  EXPECT_LT(err, 0.12);
  EXPECT_LT(err_detected, 0.10);  // the issue's acceptance
}

TEST_F(ProbeCapture, TwoBallsFillEachOthersBlindSpot) {
  const Shared& s = *shared_;
  const CameraResponse r = simulated_response(SensorModel{});
  std::vector<UnwrappedProbe> views;
  for (const MirrorBallShot* shot : {&s.front, &s.side}) {
    const Image& radiance = shot == &s.front ? s.front_radiance : s.side_radiance;
    UnwrapSpec spec;
    spec.view_dir = shot->view_dir;
    spec.reflectance = kReflectance;
    spec.ball_distance = shot->distance / shot->radius;
    spec.width = 64;
    spec.height = 32;
    spec.circle = ball_circle(*shot);
    views.push_back(unwrap_probe(merge_bracket(bracket_of(radiance, "two"), r).image, spec, "p"));
  }
  const UnwrappedProbe both = merge_unwrapped(views);
  const double err = probe_relative_l1(both.image, s.truth, both.valid);
  std::printf(
      "two balls: valid %.3f of the sphere (one: %.3f), relative L1 %.4f (absolute, "
      "true response)\n",
      both.valid_fraction, views[0].valid_fraction, err);
  EXPECT_GT(both.valid_fraction, 0.99);
  EXPECT_LT(err, 0.10);  // measured 0.058
}

TEST_F(ProbeCapture, FisheyeProbeMatchesTheDirectRender) {
  const Shared& s = *shared_;
  const HdrImage hdr =
      merge_bracket(bracket_of(s.fisheye_radiance, "fisheye"), simulated_response(SensorModel{}));
  UnwrapSpec spec;
  spec.mapping = ProbeMapping::Fisheye;
  spec.view_dir = Vec3(0, 1, 0);
  spec.up = Vec3(0, 0, -1);
  spec.fisheye_fov_deg = 190.0f;
  spec.width = 64;
  spec.height = 32;
  const UnwrappedProbe probe = unwrap_probe(hdr.image, spec, "fisheye");
  const double err = probe_relative_l1(probe.image, s.truth, probe.valid);
  std::printf("fisheye: relative L1 %.4f (absolute), valid %.3f of the sphere\n", err,
              probe.valid_fraction);
  // A probe pixel is valid when all its 6x6 samples fall inside the 190-degree field: 50 %.
  EXPECT_GT(probe.valid_fraction, 0.45);
  EXPECT_LT(err, 0.08);  // measured 0.048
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
