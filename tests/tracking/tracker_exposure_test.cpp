#include <gtest/gtest.h>
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_lock.hpp>
#include <tilf/tracking/brightness.hpp>
#include <tilf/tracking/tracker_exposure.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <nlohmann/json.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>

namespace tilf::tracking {
namespace {

using nlohmann::json;

// A camera that rounds exposure times to 100 µs steps, as V4L2's exposure_absolute does.
class FakeExposure final : public capture::ExposureControl {
 public:
  explicit FakeExposure(bool has_gain) : has_gain_(has_gain) {}
  std::string device() const override { return "/dev/video9"; }
  double lock(const capture::ExposureSetting& s) override {
    if (s.gain && !has_gain_) throw std::runtime_error("/dev/video9: has no 'gain' control");
    locked = s;
    return std::round(s.exposure_time / 1e-4) * 1e-4;
  }
  std::string restore() override { return ""; }
  std::optional<capture::ExposureSetting> locked;

 private:
  bool has_gain_;
};

class FakeSource final : public capture::FrameSource {
 public:
  explicit FakeSource(capture::ExposureControl* control) : control_(control) {
    info_.uri = control ? "v4l2:///dev/video9" : "replay://clip.mkv";
  }
  std::optional<capture::Frame> next() override { return std::nullopt; }
  void close() override {}
  void cancel() override {}
  const capture::FrameSourceInfo& info() const override { return info_; }
  capture::ExposureControl* exposure_control() override { return control_; }

 private:
  capture::ExposureControl* control_;
  capture::FrameSourceInfo info_;
};

TEST(TrackerExposure, LiveCameraIsLockedAndItsRoundedTimeScalesTheExposure) {
  FakeExposure control(true);
  FakeSource source(&control);
  TrackerCamera cam;
  cam.exposure = 4.0;  // config units: ms
  cam.lock = ExposureLock{0.00403, 2.0};
  const TrackerExposure e = settle_exposure(source, cam, false);
  ASSERT_TRUE(control.locked);
  EXPECT_DOUBLE_EQ(control.locked->exposure_time, 0.00403);
  EXPECT_EQ(control.locked->gain, 2.0);
  EXPECT_TRUE(e.locked);
  EXPECT_FALSE(e.estimating);
  ASSERT_TRUE(e.exposure);
  EXPECT_NEAR(*e.exposure, 4.0 * 0.004 / 0.00403, 1e-12);  // the camera took 4.0 ms
  EXPECT_NE(e.message.find("locked at 0.004 s"), std::string::npos) << e.message;
}

TEST(TrackerExposure, UnlockedLiveCameraIsRefusedOrLoudlyAnEstimate) {
  FakeExposure control(true);
  FakeSource source(&control);
  const TrackerCamera cam;
  try {
    settle_exposure(source, cam, false);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/video9: exposure not locked"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("camera.lock"), std::string::npos);
  }
  const TrackerExposure e = settle_exposure(source, cam, true);
  EXPECT_TRUE(e.estimating);
  EXPECT_FALSE(control.locked);
  EXPECT_NE(e.message.find("BRIGHTNESS IS AN ESTIMATE"), std::string::npos);
  // A camera without the gain control the lock asks for: its error, naming the control.
  FakeExposure no_gain(false);
  FakeSource bare(&no_gain);
  TrackerCamera with_gain;
  with_gain.lock = ExposureLock{0.004, 1.5};
  EXPECT_THROW(
      {
        try {
          settle_exposure(bare, with_gain, false);
        } catch (const std::runtime_error& err) {
          EXPECT_STREQ(err.what(), "/dev/video9: has no 'gain' control");
          throw;
        }
      },
      std::runtime_error);
  // A recording keeps its exposure: nothing to lock, no estimate.
  FakeSource replay(nullptr);
  const TrackerExposure r = settle_exposure(replay, with_gain, false);
  EXPECT_FALSE(r.locked || r.estimating || r.exposure);
}

// Frames of a gradient through a gamma-2.2 camera at four exposure times.
std::vector<capture::Frame> gamma_bracket(const std::vector<double>& times) {
  std::vector<capture::Frame> frames;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 0.5);
  for (std::size_t i = 0; i < times.size(); ++i) {
    capture::Frame f;
    f.width = 128;
    f.height = 64;
    f.sequence = static_cast<std::int64_t>(i);
    for (int y = 0; y < f.height; ++y) {
      for (int x = 0; x < f.width; ++x) {
        const double radiance =
            std::pow(2.0, -6.0 + 8.0 * (x + f.width * y) / (f.width * f.height));
        const double v = 255.0 * std::pow(std::min(1.0, radiance * times[i] * 40.0), 1.0 / 2.2);
        f.pixels.push_back(
            static_cast<std::uint8_t>(std::clamp(std::lround(v + noise(rng)), 0l, 255l)));
      }
    }
    f.exposure_time = times[i];
    frames.push_back(std::move(f));
  }
  return frames;
}

TEST(TrackerExposure, MeasuredResponseMakesBrightnessLinear) {
  const std::vector<double> times = {1.0 / 64, 1.0 / 32, 1.0 / 16, 1.0 / 8, 1.0 / 4};
  const capture::CameraResponse r =
      capture::calibrate_response(gamma_bracket(times), times, capture::ResponseMethod::Debevec);
  const auto dir = std::filesystem::path(testing::TempDir()) / "tracker_response";
  std::filesystem::create_directories(dir);
  capture::write_camera_response(dir / "response.json", r);
  json cfg = {{"camera",
               {{"width", 640},
                {"height", 480},
                {"fx", 500},
                {"fy", 500},
                {"cx", 319.5},
                {"cy", 239.5},
                {"position", {0, 1, 3}},
                {"look_at", {0, 1, 0}},
                {"response", "response.json"}}},
              {"markers", json::array({{{"id", 1}, {"light", "spot"}}})}};
  std::ofstream(dir / "tracking.json") << cfg.dump();
  const TrackingConfig c = load_tracking_config(dir / "tracking.json");
  ASSERT_EQ(c.camera.inverse_response.size(), 256u);
  ASSERT_EQ(c.sources.size(), 1u);
  EXPECT_EQ(c.sources[0].part, "camera.response");
  const ExposureModel m{1.0, 1.0, &c.camera.inverse_response};
  // Pixel levels of radiance 1 and 4 (through the true curve): the measured response reads a
  // ratio of 4 (a gamma-1 model would read 4^(1/2.2) = 1.9).
  const auto level = [](double l) {
    return static_cast<int>(std::lround(255.0 * std::pow(l / 8.0, 1.0 / 2.2)));
  };
  const double ratio = m.radiance(level(4.0)) / m.radiance(level(1.0));
  std::printf("response: radiance ratio %.3f for a true 4 (levels %d, %d)\n", ratio, level(1.0),
              level(4.0));
  EXPECT_NEAR(ratio, 4.0, 0.25);
  // gamma and response together are a contradiction.
  cfg["camera"]["gamma"] = 2.2;
  std::ofstream(dir / "tracking.json") << cfg.dump();
  try {
    load_tracking_config(dir / "tracking.json");
    FAIL();
  } catch (const TrackingConfigError& e) {
    EXPECT_EQ(e.field(), "camera.gamma");
  }
}

}  // namespace
}  // namespace tilf::tracking
