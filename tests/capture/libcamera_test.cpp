#include <gtest/gtest.h>
#include <tilf/capture/libcamera_cameras.hpp>

#include <cstdlib>

namespace tilf::capture {
namespace {

TEST(Libcamera, ManagerStartsAndListsCameras) {
  setenv("LIBCAMERA_LOG_LEVELS", "*:ERROR", 0);
  // This machine has no cameras; the call must still succeed and list what exists.
  const auto ids = list_libcamera_cameras();
  for (const auto& id : ids)
    EXPECT_FALSE(id.empty());
  EXPECT_FALSE(libcamera_version().empty());
}

}  // namespace
}  // namespace tilf::capture
