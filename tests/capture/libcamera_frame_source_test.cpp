#include <gtest/gtest.h>

#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/libcamera_cameras.hpp>
#include "open_error.hpp"

#include <cstdlib>
#include <string>

namespace tilf::capture {
namespace {

using test::open_error;

class LibcameraFrameSource : public testing::Test {
 protected:
  void SetUp() override {
    setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
    if (!list_libcamera_cameras().empty()) GTEST_SKIP() << "this host has libcamera cameras";
  }
};

TEST_F(LibcameraFrameSource, UnknownCameraIsAClearError) {
  EXPECT_EQ(open_error("libcamera://X"),
            "libcamera://X: no camera with id 'X' (cameras present: none)");
}

TEST_F(LibcameraFrameSource, NoCameraForAutoIsAClearError) {
  EXPECT_EQ(open_error("libcamera://"), "libcamera://: no camera found (cameras present: none)");
  EXPECT_NE(open_error("libcamera://auto?output=gray").find("no camera found"), std::string::npos);
}

TEST_F(LibcameraFrameSource, ManagerIsSharedAndRestarts) {
  // libcamera aborts on a second live CameraManager; listing and opening share one, and it
  // starts again after the last user let go.
  for (int i = 0; i < 3; ++i) {
    EXPECT_TRUE(list_libcamera_cameras().empty());
    EXPECT_NE(open_error("libcamera://cam" + std::to_string(i)).find("no camera"),
              std::string::npos);
  }
}

}  // namespace
}  // namespace tilf::capture
