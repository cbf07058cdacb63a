#include <tilf/capture/v4l2_device.hpp>

#include <fcntl.h>
#include <libv4l2.h>
#include <linux/videodev2.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <utility>

#include "errno_text.hpp"
#include "v4l2_major.hpp"

namespace tilf::capture {
namespace {

using detail::errno_text;

std::string field(const unsigned char* s, std::size_t n) {
  return {reinterpret_cast<const char*>(s), strnlen(reinterpret_cast<const char*>(s), n)};
}

}  // namespace

V4l2Device::V4l2Device(const std::string& path) : path_(path) {
  // Checked before opening: opening a device file read-write can act on its own (a watchdog
  // arms, a tape rewinds), so only V4L2 character devices are opened at all.
  struct stat before {};
  if (::stat(path.c_str(), &before) != 0)
    throw std::runtime_error("V4L2 device " + path + ": cannot open: " + errno_text(errno));
  if (!S_ISCHR(before.st_mode))
    throw std::runtime_error("V4L2 device " + path +
                             ": not a V4L2 device (not a character device)");
  if (::major(before.st_rdev) != detail::kV4l2Major) {
    throw std::runtime_error("V4L2 device " + path +
                             ": not a V4L2 device (character device major " +
                             std::to_string(::major(before.st_rdev)) + ", V4L2's is " +
                             std::to_string(detail::kV4l2Major) + ")");
  }
  fd_ = v4l2_open(path.c_str(), O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd_ < 0) {
    const int err = errno;
    // libv4l2 queries capabilities inside v4l2_open; ENOTTY means the file is no video device.
    throw std::runtime_error("V4L2 device " + path +
                             (err == ENOTTY ? ": not a V4L2 device: " : ": cannot open: ") +
                             errno_text(err));
  }
  // The node opened must be the one checked, not another put in its place meanwhile.
  struct stat after {};
  if (::fstat(fd_, &after) != 0 || !S_ISCHR(after.st_mode) || after.st_rdev != before.st_rdev) {
    v4l2_close(fd_);
    fd_ = -1;
    throw std::runtime_error("V4L2 device " + path + ": changed while it was being opened");
  }
  v4l2_capability cap{};
  if (v4l2_ioctl(fd_, VIDIOC_QUERYCAP, &cap) < 0) {
    const int err = errno;
    v4l2_close(fd_);
    fd_ = -1;
    throw std::runtime_error("V4L2 device " + path +
                             ": not a V4L2 device (VIDIOC_QUERYCAP): " + errno_text(err));
  }
  caps_.driver = field(cap.driver, sizeof cap.driver);
  caps_.card = field(cap.card, sizeof cap.card);
  caps_.bus = field(cap.bus_info, sizeof cap.bus_info);
  caps_.device_caps =
      (cap.capabilities & V4L2_CAP_DEVICE_CAPS) ? cap.device_caps : cap.capabilities;
  caps_.can_capture = (caps_.device_caps & V4L2_CAP_VIDEO_CAPTURE) != 0;
  caps_.can_stream = (caps_.device_caps & V4L2_CAP_STREAMING) != 0;
}

V4l2Device::~V4l2Device() {
  if (fd_ >= 0) v4l2_close(fd_);
}

V4l2Device::V4l2Device(V4l2Device&& other) noexcept
    : path_(std::move(other.path_)),
      fd_(std::exchange(other.fd_, -1)),
      caps_(std::move(other.caps_)) {}

V4l2Device& V4l2Device::operator=(V4l2Device&& other) noexcept {
  if (this != &other) {
    if (fd_ >= 0) v4l2_close(fd_);
    path_ = std::move(other.path_);
    fd_ = std::exchange(other.fd_, -1);
    caps_ = std::move(other.caps_);
  }
  return *this;
}

}  // namespace tilf::capture
