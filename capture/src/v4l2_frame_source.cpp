// v4l2:// — memory-mapped streaming from a V4L2 capture device (through libv4l2, which the
// V4l2Device wrapper opens). Buffers are dequeued with poll() and a timeout, converted into a
// Frame and queued again at once, so the driver never runs dry while the caller works.
#include <tilf/capture/exposure_lock.hpp>
#include <tilf/capture/pixel_convert.hpp>
#include <tilf/capture/v4l2_device.hpp>

#include "frame_source_openers.hpp"

#include <libv4l2.h>
#include <linux/videodev2.h>
#include <poll.h>
#include <sys/eventfd.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <limits>
#include <memory>
#include <numeric>
#include <optional>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

#include "errno_text.hpp"

namespace tilf::capture {
namespace {

using detail::errno_text;

std::string fourcc_text(std::uint32_t f) {
  std::string s;
  for (int i = 0; i < 4; ++i) {
    const char c = static_cast<char>((f >> (8 * i)) & 0xff);
    s += (c >= 32 && c < 127) ? c : '?';
  }
  while (!s.empty() && s.back() == ' ')
    s.pop_back();
  return s;
}

std::uint32_t fourcc_of(V4l2PixelFormat f) {
  switch (f) {
    case V4l2PixelFormat::Yuyv:
      return V4L2_PIX_FMT_YUYV;
    case V4l2PixelFormat::Mjpeg:
      return V4L2_PIX_FMT_MJPEG;
    case V4l2PixelFormat::Grey:
      return V4L2_PIX_FMT_GREY;
  }
  return V4L2_PIX_FMT_YUYV;
}

const char* name_of(V4l2PixelFormat f) {
  switch (f) {
    case V4l2PixelFormat::Yuyv:
      return "yuyv";
    case V4l2PixelFormat::Mjpeg:
      return "mjpeg";
    case V4l2PixelFormat::Grey:
      return "grey";
  }
  return "?";
}

// ioctl through libv4l2, retried on EINTR; returns 0 or the errno.
int xioctl(int fd, unsigned long request, void* arg) {
  int rc;
  do {
    rc = v4l2_ioctl(fd, request, arg);
  } while (rc < 0 && errno == EINTR);
  return rc < 0 ? errno : 0;
}

// One driver buffer mapped into this process; unmapped by the destructor.
class MappedBuffer {
 public:
  MappedBuffer(int fd, std::size_t length, std::int64_t offset) : length_(length) {
    void* const p = v4l2_mmap(nullptr, length, PROT_READ | PROT_WRITE, MAP_SHARED, fd, offset);
    if (p == MAP_FAILED) throw std::runtime_error("mmap of a driver buffer: " + errno_text(errno));
    addr_ = p;
  }
  ~MappedBuffer() {
    if (addr_) v4l2_munmap(addr_, length_);
  }
  MappedBuffer(const MappedBuffer&) = delete;
  MappedBuffer& operator=(const MappedBuffer&) = delete;
  MappedBuffer(MappedBuffer&& o) noexcept
      : addr_(std::exchange(o.addr_, nullptr)), length_(std::exchange(o.length_, 0)) {}
  MappedBuffer& operator=(MappedBuffer&&) = delete;

  std::span<const std::uint8_t> bytes(std::size_t used) const {
    return {static_cast<const std::uint8_t*>(addr_), std::min(used, length_)};
  }

 private:
  void* addr_ = nullptr;
  std::size_t length_ = 0;
};

// STREAMON for its lifetime: STREAMOFF in the destructor returns every buffer to userspace, so
// it must go before the buffers are unmapped (declare it after them).
class StreamingGuard {
 public:
  explicit StreamingGuard(int fd) : fd_(fd) {}
  ~StreamingGuard() {
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    xioctl(fd_, VIDIOC_STREAMOFF, &type);  // fails harmlessly on a vanished device
  }
  StreamingGuard(const StreamingGuard&) = delete;
  StreamingGuard& operator=(const StreamingGuard&) = delete;

 private:
  int fd_;
};

// An eventfd that cancel() signals and next() polls beside the device, so that stopping does
// not wait out timeout_ms (up to ten minutes).
class WakeFd {
 public:
  WakeFd() : fd_(::eventfd(0, EFD_CLOEXEC | EFD_NONBLOCK)) {
    if (fd_ < 0) throw std::runtime_error("eventfd: " + errno_text(errno));
  }
  ~WakeFd() { ::close(fd_); }
  WakeFd(const WakeFd&) = delete;
  WakeFd& operator=(const WakeFd&) = delete;

  int fd() const { return fd_; }
  void signal() const {
    const std::uint64_t one = 1;
    [[maybe_unused]] const ssize_t n = ::write(fd_, &one, sizeof one);  // full counter: signalled
  }

 private:
  int fd_;
};

class V4l2FrameSource final : public FrameSource {
 public:
  explicit V4l2FrameSource(const V4l2SourceOptions& options) : options_(options) {
    try {
      device_.emplace(options.device);
    } catch (const std::runtime_error& e) {
      fail(e.what());
    }
    const V4l2Capabilities& caps = device_->capabilities();
    const std::string who = "'" + caps.card + "' (driver " + caps.driver + ")";
    if (!caps.can_capture)
      fail("not a V4L2 video capture device: " + who + " cannot capture video");
    if (!caps.can_stream) fail(who + " does not support streaming I/O");
    negotiate_format();
    negotiate_rate();
    map_buffers();
    v4l2_buf_type type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (const int err = xioctl(fd(), VIDIOC_STREAMON, &type)) fail_ioctl("VIDIOC_STREAMON", err);
    streaming_.emplace(fd());
    info_.uri = options.uri;
    info_.kind = "v4l2";
  }

  std::optional<Frame> next() override {
    if (!device_ || cancelled_) return std::nullopt;
    for (;;) {
      pollfd fds[2] = {{fd(), POLLIN, 0}, {wake_.fd(), POLLIN, 0}};
      const int rc = ::poll(fds, 2, options_.timeout_ms);
      if (rc < 0) {
        if (errno == EINTR) continue;
        fail("poll: " + errno_text(errno));
      }
      if (cancelled_) return std::nullopt;
      const pollfd& p = fds[0];
      if (rc == 0) {
        fail("no frame within " + std::to_string(options_.timeout_ms) +
             " ms (device stalled or unplugged)");
      }
      if (p.revents & (POLLERR | POLLHUP | POLLNVAL))
        fail("device disconnected or failed (poll reported an error)");
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      if (const int err = xioctl(fd(), VIDIOC_DQBUF, &buf)) {
        if (err == EAGAIN) continue;  // woken without a filled buffer
        if (err == ENODEV || err == EIO)
          fail("device disconnected (VIDIOC_DQBUF: " + errno_text(err) + ")");
        fail_ioctl("VIDIOC_DQBUF", err);
      }
      return deliver(buf);
    }
  }

  void close() override {
    // Order matters: stop streaming, unmap, then close the descriptor (the controls use it).
    exposure_.reset();
    controls_.reset();
    streaming_.reset();
    buffers_.clear();
    device_.reset();
  }

  ExposureControl* exposure_control() override {
    if (!device_) return nullptr;
    if (!controls_) {
      controls_ = v4l2_controls(*device_);
      exposure_ = exposure_through(*controls_);
    }
    return exposure_.get();
  }
  // Every driver buffer may hold a frame exposed before the change, and the sensor's current
  // frame too.
  int frames_in_flight() const override { return static_cast<int>(buffers_.size()) + 1; }

  void cancel() override {
    cancelled_ = true;
    wake_.signal();
  }

  const FrameSourceInfo& info() const override { return info_; }

 private:
  [[noreturn]] void fail(const std::string& what) const {
    throw FrameSourceError(options_.uri + ": " + what);
  }

  [[noreturn]] void fail_ioctl(const char* call, int err) const {
    if (err == EBUSY)
      fail(std::string("device is busy (") + call +
           ": another program is streaming from it or holds its buffers)");
    if (err == ENODEV || err == EIO)
      fail(std::string("device disconnected (") + call + ": " + errno_text(err) + ")");
    fail(std::string(call) + " failed: " + errno_text(err));
  }

  int fd() const { return device_->fd(); }

  std::string offered_formats() const {
    std::string list;
    for (std::uint32_t i = 0;; ++i) {
      v4l2_fmtdesc d{};
      d.index = i;
      d.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      if (xioctl(fd(), VIDIOC_ENUM_FMT, &d) != 0) break;
      if (d.flags & V4L2_FMT_FLAG_EMULATED) continue;  // libv4l2's own conversions
      list += (list.empty() ? "" : ", ") + fourcc_text(d.pixelformat);
    }
    return list.empty() ? "none listed" : list;
  }

  void negotiate_format() {
    v4l2_format fmt{};
    fmt.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    if (const int err = xioctl(fd(), VIDIOC_G_FMT, &fmt)) fail_ioctl("VIDIOC_G_FMT", err);
    const std::uint32_t wanted = fourcc_of(options_.format);
    fmt.fmt.pix.pixelformat = wanted;
    if (options_.width > 0) fmt.fmt.pix.width = static_cast<std::uint32_t>(options_.width);
    if (options_.height > 0) fmt.fmt.pix.height = static_cast<std::uint32_t>(options_.height);
    fmt.fmt.pix.field = V4L2_FIELD_NONE;
    fmt.fmt.pix.bytesperline = 0;  // let the driver choose its padding
    if (const int err = xioctl(fd(), VIDIOC_S_FMT, &fmt)) fail_ioctl("VIDIOC_S_FMT", err);
    // Read back what the driver really set: S_FMT may adjust silently.
    if (const int err = xioctl(fd(), VIDIOC_G_FMT, &fmt)) fail_ioctl("VIDIOC_G_FMT", err);
    if (fmt.fmt.pix.pixelformat != wanted) {
      fail(std::string("format=") + name_of(options_.format) +
           " is not supported: the driver chose " + fourcc_text(fmt.fmt.pix.pixelformat) +
           " instead (device offers: " + offered_formats() + ")");
    }
    width_ = static_cast<int>(fmt.fmt.pix.width);
    height_ = static_cast<int>(fmt.fmt.pix.height);
    if (width_ <= 0 || height_ <= 0) fail("driver reported an empty frame size");
    const std::size_t bpp = options_.format == V4l2PixelFormat::Yuyv ? 2 : 1;
    stride_ = fmt.fmt.pix.bytesperline != 0 ? fmt.fmt.pix.bytesperline : bpp * width_;
    info_.width = width_;
    info_.height = height_;
  }

  void negotiate_rate() {
    v4l2_streamparm parm{};
    parm.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    const int get_err = xioctl(fd(), VIDIOC_G_PARM, &parm);
    if (options_.fps > 0.0) {
      if (get_err != 0 || !(parm.parm.capture.capability & V4L2_CAP_TIMEPERFRAME))
        fail("fps: the device cannot set its frame rate (omit fps= to use its default)");
      // timeperframe is a fraction of seconds: 1000 / (fps * 1000) keeps 0.001 fps precision.
      const auto num = 1000u;
      const auto den = static_cast<std::uint32_t>(std::lround(options_.fps * 1000.0));
      const std::uint32_t g = std::gcd(num, den);
      parm.parm.capture.timeperframe = {num / g, den / g};
      if (const int err = xioctl(fd(), VIDIOC_S_PARM, &parm)) fail_ioctl("VIDIOC_S_PARM", err);
    } else if (get_err != 0) {
      return;  // the rate is unknown; info().fps stays 0
    }
    const v4l2_fract tpf = parm.parm.capture.timeperframe;
    if (tpf.numerator > 0 && tpf.denominator > 0)
      info_.fps = static_cast<double>(tpf.denominator) / tpf.numerator;
  }

  void map_buffers() {
    v4l2_requestbuffers req{};
    req.count = static_cast<std::uint32_t>(options_.buffers);
    req.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
    req.memory = V4L2_MEMORY_MMAP;
    if (const int err = xioctl(fd(), VIDIOC_REQBUFS, &req)) {
      if (err == EINVAL) fail("device does not support memory-mapped streaming");
      fail_ioctl("VIDIOC_REQBUFS", err);
    }
    if (req.count < 2) fail("driver granted only " + std::to_string(req.count) + " buffer(s)");
    buffers_.reserve(req.count);
    for (std::uint32_t i = 0; i < req.count; ++i) {
      v4l2_buffer buf{};
      buf.type = V4L2_BUF_TYPE_VIDEO_CAPTURE;
      buf.memory = V4L2_MEMORY_MMAP;
      buf.index = i;
      if (const int err = xioctl(fd(), VIDIOC_QUERYBUF, &buf)) fail_ioctl("VIDIOC_QUERYBUF", err);
      try {
        buffers_.emplace_back(fd(), buf.length, static_cast<std::int64_t>(buf.m.offset));
      } catch (const std::runtime_error& e) {
        fail(e.what());
      }
      if (const int err = xioctl(fd(), VIDIOC_QBUF, &buf)) fail_ioctl("VIDIOC_QBUF", err);
    }
  }

  std::int64_t timestamp_of(const v4l2_buffer& buf) const {
    if ((buf.flags & V4L2_BUF_FLAG_TIMESTAMP_MASK) == V4L2_BUF_FLAG_TIMESTAMP_MONOTONIC) {
      return static_cast<std::int64_t>(buf.timestamp.tv_sec) * 1'000'000'000 +
             static_cast<std::int64_t>(buf.timestamp.tv_usec) * 1'000;
    }
    // The driver gives no usable capture time: the dequeue time on the same clock is the
    // closest honest stand-in.
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    return static_cast<std::int64_t>(now.tv_sec) * 1'000'000'000 + now.tv_nsec;
  }

  Frame convert(const v4l2_buffer& buf) const {
    if (buf.index >= buffers_.size()) fail("driver returned an unknown buffer index");
    if (buf.flags & V4L2_BUF_FLAG_ERROR)
      fail("corrupt frame (the driver flagged the buffer as damaged)");
    const std::span<const std::uint8_t> bytes = buffers_[buf.index].bytes(buf.bytesused);
    Frame f;
    f.format = options_.output;
    if (options_.format == V4l2PixelFormat::Mjpeg) {
      DecodedImage d = decode_jpeg(bytes, options_.output);
      f.width = d.width;
      f.height = d.height;
      f.pixels = std::move(d.pixels);
      return f;
    }
    RawImage raw;
    raw.format =
        options_.format == V4l2PixelFormat::Yuyv ? RawPixelFormat::Yuyv : RawPixelFormat::Gray8;
    raw.width = width_;
    raw.height = height_;
    raw.plane0 = bytes;
    raw.stride0 = stride_;
    f.width = width_;
    f.height = height_;
    f.pixels = convert_pixels(raw, options_.output);
    return f;
  }

  // Converts the dequeued buffer and hands it back to the driver, also when the frame turned
  // out corrupt: the error is reported and the stream stays usable for the next call.
  Frame deliver(v4l2_buffer& buf) {
    std::optional<Frame> frame;
    std::string error;
    try {
      frame = convert(buf);
    } catch (const FrameSourceError& e) {
      error = e.what();
    } catch (const std::invalid_argument& e) {
      error = options_.uri + ": corrupt frame: " + e.what();
    }
    const std::int64_t t = timestamp_of(buf);
    if (const int err = xioctl(fd(), VIDIOC_QBUF, &buf)) fail_ioctl("VIDIOC_QBUF", err);
    if (!frame) throw FrameSourceError(error);
    // Strictly increasing even when a driver repeats a timestamp.
    frame->timestamp_ns = std::max(t, last_timestamp_ + 1);
    last_timestamp_ = frame->timestamp_ns;
    frame->sequence = sequence_++;
    return std::move(*frame);
  }

  V4l2SourceOptions options_;
  FrameSourceInfo info_;
  WakeFd wake_;
  std::atomic<bool> cancelled_{false};
  int width_ = 0;
  int height_ = 0;
  std::size_t stride_ = 0;
  std::int64_t last_timestamp_ = std::numeric_limits<std::int64_t>::min();
  std::int64_t sequence_ = 0;
  // Destroyed bottom-up: STREAMOFF, munmap every buffer, close the descriptor.
  std::optional<V4l2Device> device_;
  std::vector<MappedBuffer> buffers_;
  std::optional<StreamingGuard> streaming_;
  std::unique_ptr<CameraControls> controls_;   // refers to *device_: reset before it
  std::unique_ptr<ExposureControl> exposure_;  // refers to *controls_: reset before it
};

}  // namespace

std::unique_ptr<FrameSource> open_v4l2_source(const V4l2SourceOptions& options) {
  return std::make_unique<V4l2FrameSource>(options);
}

}  // namespace tilf::capture
