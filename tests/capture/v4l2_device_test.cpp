#include <gtest/gtest.h>
#include <tilf/capture/v4l2_device.hpp>

#include <filesystem>
#include <fstream>

namespace tilf::capture {
namespace {

TEST(V4l2Device, MissingDeviceIsAClearError) {
  try {
    V4l2Device dev("/dev/video97");
    FAIL() << "opened a device that should not exist";
  } catch (const std::runtime_error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("/dev/video97"), std::string::npos) << msg;
    EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
  }
}

TEST(V4l2Device, NonDeviceFileIsAClearError) {
  const auto path = std::filesystem::path(testing::TempDir()) / "not-a-camera";
  std::ofstream(path) << "plain file";
  try {
    V4l2Device dev(path.string());
    FAIL() << "a plain file opened as a camera";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not a V4L2 device"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tilf::capture
