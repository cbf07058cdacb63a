// libcamera exposure locking against a ControlInfoMap built as a camera's pipeline handler
// builds it (no device on this host): the controls a bracket needs, missing ones, ranges.
#include <gtest/gtest.h>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/frame_source_uri.hpp>
#include <tilf/capture/libcamera_exposure.hpp>

#include <libcamera/control_ids.h>

namespace tilf::capture {
namespace {

namespace lc = libcamera;

lc::ControlInfoMap camera_controls(bool with_ae, bool with_gain) {
  lc::ControlInfoMap::Map m;
  if (with_ae) m.emplace(&lc::controls::AeEnable, lc::ControlInfo(false, true));
  m.emplace(&lc::controls::ExposureTime,
            lc::ControlInfo(static_cast<std::int32_t>(100), static_cast<std::int32_t>(200000)));
  if (with_gain) m.emplace(&lc::controls::AnalogueGain, lc::ControlInfo(1.0f, 16.0f));
  return lc::ControlInfoMap(std::move(m), lc::controls::controls);
}

std::string lock_error(const lc::ControlInfoMap& info, const LibcameraExposure& s) {
  try {
    libcamera_exposure_controls(info, s, "cam0");
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(LibcameraExposure, SetsAutoExposureOffTimeAndGain) {
  const lc::ControlInfoMap info = camera_controls(true, true);
  const lc::ControlList list = libcamera_exposure_controls(info, {1.0 / 250.0, 2.0f}, "cam0");
  ASSERT_TRUE(list.contains(lc::controls::AeEnable.id()));
  EXPECT_EQ(list.get(lc::controls::AeEnable), std::optional<bool>(false));
  EXPECT_EQ(list.get(lc::controls::ExposureTime), std::optional<std::int32_t>(4000));  // µs
  EXPECT_EQ(list.get(lc::controls::AnalogueGain), std::optional<float>(2.0f));
  const lc::ControlList no_gain = libcamera_exposure_controls(info, {0.01, std::nullopt}, "cam0");
  EXPECT_FALSE(no_gain.contains(lc::controls::AnalogueGain.id()));
}

TEST(LibcameraExposure, MissingControlsAndRangesAreNamed) {
  EXPECT_NE(lock_error(camera_controls(false, true), {0.01, std::nullopt})
                .find("camera 'cam0' has no 'AeEnable' control"),
            std::string::npos);
  EXPECT_NE(
      lock_error(camera_controls(true, false), {0.01, 2.0f}).find("has no 'AnalogueGain' control"),
      std::string::npos);
  EXPECT_NE(lock_error(camera_controls(true, true), {1.0, std::nullopt})
                .find("is outside its 'ExposureTime' range [100, 200000]"),
            std::string::npos);
  EXPECT_NE(lock_error(camera_controls(true, true), {0.01, 32.0f}).find("'AnalogueGain' range"),
            std::string::npos);
  EXPECT_NE(lock_error(camera_controls(true, true), {0.0, std::nullopt}).find("exposure time"),
            std::string::npos);
}

// A session's bracket through libcamera: each lock() replaces what the requests queued next
// carry; restore() hands them back what the stream started with.
TEST(LibcameraBracketExposure, EachLockIsWhatTheNextRequestsCarryAndRestoreUndoesIt) {
  const lc::ControlInfoMap info = camera_controls(true, true);
  LibcameraBracketExposure automatic(info, "cam0", std::nullopt);
  EXPECT_TRUE(automatic.controls().empty());  // before a bracket: the camera's own
  EXPECT_DOUBLE_EQ(automatic.lock({1.0 / 3000.0, 4.0}), 333e-6);  // whole µs
  EXPECT_EQ(automatic.controls().get(lc::controls::AeEnable), std::optional<bool>(false));
  EXPECT_EQ(automatic.controls().get(lc::controls::ExposureTime), std::optional<std::int32_t>(333));
  EXPECT_EQ(automatic.controls().get(lc::controls::AnalogueGain), std::optional<float>(4.0f));
  automatic.lock({0.01, std::nullopt});
  EXPECT_EQ(automatic.controls().get(lc::controls::ExposureTime),
            std::optional<std::int32_t>(10000));
  EXPECT_FALSE(automatic.controls().contains(lc::controls::AnalogueGain.id()));
  // A refused setting leaves the last one in place.
  EXPECT_THROW(automatic.lock({1.0, std::nullopt}), std::runtime_error);
  EXPECT_EQ(automatic.controls().get(lc::controls::ExposureTime),
            std::optional<std::int32_t>(10000));
  EXPECT_EQ(automatic.restore(), "");
  EXPECT_EQ(automatic.controls().get(lc::controls::AeEnable), std::optional<bool>(true));
  EXPECT_FALSE(automatic.controls().contains(lc::controls::ExposureTime.id()));
  // A stream started at a locked exposure (libcamera://…?exposure_s=) goes back to it.
  LibcameraBracketExposure locked(info, "cam0",
                                  libcamera_exposure_controls(info, {0.004, std::nullopt}, "cam0"));
  locked.lock({0.001, std::nullopt});
  locked.restore();
  EXPECT_EQ(locked.controls().get(lc::controls::AeEnable), std::optional<bool>(false));
  EXPECT_EQ(locked.controls().get(lc::controls::ExposureTime), std::optional<std::int32_t>(4000));
  EXPECT_EQ(locked.device(), "camera 'cam0'");
}

}  // namespace
}  // namespace tilf::capture

namespace tilf::capture {
namespace {

TEST(LibcameraExposure, UriCarriesTheLockedExposure) {
  const LibcameraSourceOptions o =
      libcamera_options(parse_frame_source_uri("libcamera://cam0?exposure_s=0.004&gain=2"));
  EXPECT_DOUBLE_EQ(o.exposure_s, 0.004);
  EXPECT_FLOAT_EQ(o.analogue_gain, 2.0f);
  EXPECT_EQ(libcamera_options(parse_frame_source_uri("libcamera://cam0")).exposure_s, 0.0);
  EXPECT_THROW(libcamera_options(parse_frame_source_uri("libcamera://cam0?gain=2")),
               FrameSourceError);
  EXPECT_THROW(libcamera_options(parse_frame_source_uri("libcamera://cam0?exposure_s=-1")),
               FrameSourceError);
}

}  // namespace
}  // namespace tilf::capture
