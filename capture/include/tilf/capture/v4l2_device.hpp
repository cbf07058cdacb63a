#pragma once
// An open V4L2 video device (through libv4l2, which converts exotic pixel formats). The file
// descriptor is owned and closed by the destructor. Errors throw std::runtime_error naming the
// device and the system's reason.
#include <cstdint>
#include <string>

namespace tilf::capture {

struct V4l2Capabilities {
  std::string driver;
  std::string card;
  std::string bus;
  std::uint32_t device_caps = 0;
  bool can_capture = false;  // V4L2_CAP_VIDEO_CAPTURE
  bool can_stream = false;   // V4L2_CAP_STREAMING (memory-mapped buffers)
};

class V4l2Device {
 public:
  explicit V4l2Device(const std::string& path);
  ~V4l2Device();
  V4l2Device(const V4l2Device&) = delete;
  V4l2Device& operator=(const V4l2Device&) = delete;
  V4l2Device(V4l2Device&& other) noexcept;
  V4l2Device& operator=(V4l2Device&& other) noexcept;

  const std::string& path() const { return path_; }
  const V4l2Capabilities& capabilities() const { return caps_; }
  int fd() const { return fd_; }

 private:
  std::string path_;
  int fd_ = -1;
  V4l2Capabilities caps_;
};

}  // namespace tilf::capture
