#include <gtest/gtest.h>

#include <tilf/capture/frame_source.hpp>
#include "open_error.hpp"

#include <filesystem>
#include <fstream>
#include <string>

namespace tilf::capture {
namespace {

using test::open_error;

TEST(V4l2FrameSource, MissingDeviceNamesThePath) {
  const std::string msg = open_error("v4l2:///dev/video97?width=640&height=480");
  EXPECT_EQ(msg.rfind("v4l2:///dev/video97", 0), 0u) << msg;
  EXPECT_NE(msg.find("/dev/video97: cannot open"), std::string::npos) << msg;
  EXPECT_NE(msg.find("No such file or directory"), std::string::npos) << msg;
}

TEST(V4l2FrameSource, RegularFileIsNotACaptureDevice) {
  const auto path = std::filesystem::path(testing::TempDir()) / "v4l2_not_a_camera";
  std::ofstream(path) << "plain file";
  const std::string msg = open_error("v4l2://" + path.string());
  EXPECT_NE(msg.find("not a V4L2 device"), std::string::npos) << msg;
  EXPECT_NE(msg.find(path.string()), std::string::npos) << msg;
}

TEST(V4l2FrameSource, DevNullIsNotACaptureDevice) {
  const std::string msg = open_error("v4l2:///dev/null");
  EXPECT_NE(msg.find("not a V4L2 device"), std::string::npos) << msg;
}

}  // namespace
}  // namespace tilf::capture
