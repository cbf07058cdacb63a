// Real probe capture on the camera simulator against path-traced truth: HDR merge, ball
// detection and unwrap against the probe path-traced directly at the ball's centre, for a
// mirror ball (circle given and detected, response true and recovered), two balls and a
// fisheye. Label "accuracy": Release only (a studio render of a few seconds).
#include <gtest/gtest.h>
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/latlong.hpp>
#include <tilf/render/scene_loader.hpp>

#include <cmath>
#include <filesystem>
#include <memory>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

const Vec3 kBall(0.3f, 1.0f, 0.2f);   // in the studio's capture region
constexpr float kReflectance = 0.7f;  // a chrome ball's; its rim shows against the room

fs::path probe_temp_dir(const std::string& name) {
  const fs::path d = fs::path(testing::TempDir()) / ("probe_accuracy_" + name);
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

TEST_F(ProbeCapture, DetectsTheBallToAQuarterPixel) {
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
  EXPECT_LT(err_detected, 0.10);  // the acceptance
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

}  // namespace
}  // namespace tilf::capture
