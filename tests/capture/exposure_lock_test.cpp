// Exposure locking against a fake camera (this machine has no video device): what is set, in
// which order, and the errors for missing controls and values out of range.
#include <gtest/gtest.h>
#include <linux/videodev2.h>
#include <tilf/capture/exposure_lock.hpp>

#include <map>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tilf::capture {
namespace {

class FakeControls final : public CameraControls {
 public:
  std::map<std::uint32_t, ControlRange> ranges;
  std::map<std::uint32_t, std::int64_t> values;
  std::vector<std::pair<std::uint32_t, std::int64_t>> sets;
  std::uint32_t refused = 0;  // a control whose set fails

  std::optional<ControlRange> query(std::uint32_t id) override {
    const auto it = ranges.find(id);
    return it == ranges.end() ? std::nullopt : std::optional<ControlRange>(it->second);
  }
  std::optional<std::int64_t> get(std::uint32_t id) override {
    const auto it = values.find(id);
    return it == values.end() ? std::nullopt : std::optional<std::int64_t>(it->second);
  }
  void set(std::uint32_t id, std::int64_t value) override {
    if (id == refused)
      throw std::runtime_error("V4L2 device /dev/fake: setting control " + std::to_string(id) +
                               " failed");
    sets.emplace_back(id, value);
    values[id] = value;
  }
  std::string device() const override { return "V4L2 device /dev/fake"; }
};

FakeControls webcam() {
  FakeControls c;
  c.ranges[V4L2_CID_EXPOSURE_AUTO] = {0, 3, 1};
  c.ranges[V4L2_CID_EXPOSURE_ABSOLUTE] = {3, 2047, 1};  // 0.3 ms .. 0.2 s
  c.ranges[V4L2_CID_GAIN] = {0, 255, 1};
  c.values = {{V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY},
              {V4L2_CID_EXPOSURE_ABSOLUTE, 156},
              {V4L2_CID_GAIN, 64}};
  return c;
}

std::string lock_error(FakeControls& c, const ExposureSetting& s) {
  try {
    lock_exposure(c, s);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ExposureLock, ManualModeThenExposureThenGain) {
  FakeControls c = webcam();
  EXPECT_DOUBLE_EQ(lock_exposure(c, {1.0 / 60.0, 32}), 0.0167);  // 167 units of 100 µs
  const std::vector<std::pair<std::uint32_t, std::int64_t>> expected = {
      {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL},
      {V4L2_CID_EXPOSURE_ABSOLUTE, 167},
      {V4L2_CID_GAIN, 32}};
  EXPECT_EQ(c.sets, expected);
}

TEST(ExposureLock, MissingControlsAndRangesAreNamedAndNothingIsSet) {
  FakeControls no_exposure = webcam();
  no_exposure.ranges.erase(V4L2_CID_EXPOSURE_ABSOLUTE);
  EXPECT_NE(lock_error(no_exposure, {0.01, std::nullopt})
                .find("/dev/fake has no 'exposure, absolute' control"),
            std::string::npos);
  FakeControls no_gain = webcam();
  no_gain.ranges.erase(V4L2_CID_GAIN);
  EXPECT_NE(lock_error(no_gain, {0.01, 8}).find("has no 'gain' control"), std::string::npos);
  EXPECT_EQ(lock_exposure(no_gain, {0.01, std::nullopt}), 0.01);  // gain left alone: fine
  FakeControls c = webcam();
  const std::string e = lock_error(c, {1.0, std::nullopt});
  EXPECT_NE(e.find("exposure 1.000000 s is outside its 'exposure, absolute' range [3, 2047]"),
            std::string::npos)
      << e;
  EXPECT_TRUE(c.sets.empty());
  FakeControls auto_only = webcam();
  auto_only.ranges[V4L2_CID_EXPOSURE_AUTO] = {3, 3, 1};  // aperture priority only
  EXPECT_NE(lock_error(auto_only, {0.01, std::nullopt}).find("no manual mode"), std::string::npos);
}

TEST(SavedExposure, SetsBackGainExposureThenTheAutoMode) {
  FakeControls c = webcam();
  const auto before = c.values;
  {
    SavedExposure saved(c);
    lock_exposure(c, {0.001, 8});
    EXPECT_EQ(c.values.at(V4L2_CID_EXPOSURE_AUTO), V4L2_EXPOSURE_MANUAL);
  }  // destroyed without restore(): the session ended on an error
  EXPECT_EQ(c.values, before);
  const std::vector<std::pair<std::uint32_t, std::int64_t>> back(c.sets.end() - 3, c.sets.end());
  const std::vector<std::pair<std::uint32_t, std::int64_t>> expected = {
      {V4L2_CID_GAIN, 64},
      {V4L2_CID_EXPOSURE_ABSOLUTE, 156},
      {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY}};
  EXPECT_EQ(back, expected);
}

TEST(SavedExposure, EachControlIsTriedAndTheFailuresAreNamed) {
  FakeControls c = webcam();
  c.ranges.erase(V4L2_CID_GAIN);  // a camera without gain: nothing saved for it
  {
    SavedExposure saved(c);
    lock_exposure(c, {0.001, std::nullopt});
    c.refused = V4L2_CID_EXPOSURE_ABSOLUTE;
    c.sets.clear();
    const std::string failed = saved.restore();
    EXPECT_NE(
        failed.find("/dev/fake: setting control " + std::to_string(V4L2_CID_EXPOSURE_ABSOLUTE)),
        std::string::npos)
        << failed;
    const std::vector<std::pair<std::uint32_t, std::int64_t>> expected = {
        {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_APERTURE_PRIORITY}};
    EXPECT_EQ(c.sets, expected);  // the mode is set back even though the exposure was refused
    c.sets.clear();
  }
  EXPECT_TRUE(c.sets.empty());  // restored once: the destructor sets nothing more
}

TEST(ExposureLock, AMissingDeviceIsAClearError) {
  try {
    V4l2Device d("/dev/video-tilf-none");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/dev/video-tilf-none: cannot open"), std::string::npos);
  }
}

}  // namespace
}  // namespace tilf::capture
