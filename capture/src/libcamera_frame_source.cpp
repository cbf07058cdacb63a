// libcamera:// — frames from a libcamera camera (0.0.3 API). libcamera completes requests on
// its own thread; the completion handler only queues the request, and next() converts it on
// the caller's thread and queues it again with the same buffer.
#include <tilf/capture/libcamera_exposure.hpp>
#include <tilf/capture/pixel_convert.hpp>

#include "frame_source_openers.hpp"
#include "libcamera_manager.hpp"

#include <libcamera/libcamera.h>
#include <sys/mman.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <span>
#include <stdexcept>
#include <utility>
#include <vector>

namespace tilf::capture {
namespace {

namespace lc = libcamera;

// The layouts convert_pixels understands, by libcamera (DRM) fourcc; MJPEG is decoded instead.
struct KnownFormat {
  lc::PixelFormat format;
  std::optional<RawPixelFormat> raw;  // nullopt: MJPEG
};

const std::vector<KnownFormat>& known_formats(PixelFormat output) {
  // Preference order: no conversion for the requested output first.
  static const std::vector<KnownFormat> bgr = {
      {lc::formats::RGB888, RawPixelFormat::Bgr24}, {lc::formats::XRGB8888, RawPixelFormat::Bgrx32},
      {lc::formats::BGR888, RawPixelFormat::Rgb24}, {lc::formats::XBGR8888, RawPixelFormat::Rgbx32},
      {lc::formats::YUYV, RawPixelFormat::Yuyv},    {lc::formats::NV12, RawPixelFormat::Nv12},
      {lc::formats::MJPEG, std::nullopt},           {lc::formats::R8, RawPixelFormat::Gray8}};
  static const std::vector<KnownFormat> gray = {
      {lc::formats::R8, RawPixelFormat::Gray8},        {lc::formats::NV12, RawPixelFormat::Nv12},
      {lc::formats::YUYV, RawPixelFormat::Yuyv},       {lc::formats::RGB888, RawPixelFormat::Bgr24},
      {lc::formats::XRGB8888, RawPixelFormat::Bgrx32}, {lc::formats::BGR888, RawPixelFormat::Rgb24},
      {lc::formats::XBGR8888, RawPixelFormat::Rgbx32}, {lc::formats::MJPEG, std::nullopt}};
  return output == PixelFormat::Bgr8 ? bgr : gray;
}

std::string join_ids(const std::vector<std::shared_ptr<lc::Camera>>& cameras) {
  std::string s;
  for (const auto& c : cameras)
    s += (s.empty() ? "'" : ", '") + c->id() + "'";
  return s.empty() ? "none" : s;
}

// One dmabuf mapped read-only; unmapped by the destructor.
class MappedRegion {
 public:
  MappedRegion(int fd, std::size_t length) : length_(length) {
    void* const p = ::mmap(nullptr, length, PROT_READ, MAP_SHARED, fd, 0);
    if (p == MAP_FAILED)
      throw std::runtime_error(std::string("mmap of a frame buffer: ") + std::strerror(errno));
    addr_ = p;
  }
  ~MappedRegion() {
    if (addr_) ::munmap(addr_, length_);
  }
  MappedRegion(const MappedRegion&) = delete;
  MappedRegion& operator=(const MappedRegion&) = delete;
  MappedRegion(MappedRegion&& o) noexcept
      : addr_(std::exchange(o.addr_, nullptr)), length_(std::exchange(o.length_, 0)) {}
  MappedRegion& operator=(MappedRegion&&) = delete;

  const std::uint8_t* data() const { return static_cast<const std::uint8_t*>(addr_); }

 private:
  void* addr_ = nullptr;
  std::size_t length_ = 0;
};

class LibcameraFrameSource final : public FrameSource {
 public:
  explicit LibcameraFrameSource(const LibcameraSourceOptions& options) : options_(options) {
    info_.uri = options.uri;
    info_.kind = "libcamera";
    try {
      open();
    } catch (...) {
      shutdown();  // the destructor does not run for a half-built object
      throw;
    }
  }

  ~LibcameraFrameSource() override { shutdown(); }
  LibcameraFrameSource(const LibcameraFrameSource&) = delete;
  LibcameraFrameSource& operator=(const LibcameraFrameSource&) = delete;

  std::optional<Frame> next() override {
    for (;;) {
      if (!started_) return std::nullopt;
      lc::Request* request = nullptr;
      {
        std::unique_lock lock(mutex_);
        const bool ready = completed_cv_.wait_for(
            lock, std::chrono::milliseconds(options_.timeout_ms),
            [&] { return !completed_.empty() || disconnected_ || cancelled_; });
        if (cancelled_) return std::nullopt;
        if (disconnected_) fail("camera disconnected");
        if (!ready) {
          fail("no frame within " + std::to_string(options_.timeout_ms) +
               " ms (camera stalled or unplugged)");
        }
        request = completed_.front();
        completed_.pop_front();
      }
      if (request->status() == lc::Request::RequestCancelled) {
        requeue(request);
        continue;
      }
      return deliver(request);
    }
  }

  void close() override { shutdown(); }

  void cancel() override {
    {
      const std::lock_guard lock(mutex_);
      cancelled_ = true;
    }
    completed_cv_.notify_all();
  }

  const FrameSourceInfo& info() const override { return info_; }

  ExposureControl* exposure_control() override { return exposure_ ? &*exposure_ : nullptr; }
  // Every queued request was queued with the controls before the change, and libcamera applies
  // a sensor control a couple of frames late (its DelayedControls); the frames' metadata says
  // which exposure each had, and take_controlled_bracket waits for it past these.
  int frames_in_flight() const override { return static_cast<int>(requests_.size()) + 2; }

 private:
  struct PlaneView {
    const std::uint8_t* data = nullptr;
    std::size_t length = 0;
  };

  [[noreturn]] void fail(const std::string& what) const {
    throw FrameSourceError(options_.uri + ": " + what);
  }

  void open() {
    try {
      manager_ = shared_camera_manager();
    } catch (const std::runtime_error& e) {
      fail(e.what());
    }
    const std::vector<std::shared_ptr<lc::Camera>> cameras = manager_->cameras();
    if (options_.camera_id.empty()) {
      if (cameras.empty()) fail("no camera found (cameras present: none)");
      camera_ = cameras.front();
    } else {
      camera_ = manager_->get(options_.camera_id);
      if (!camera_) {
        fail("no camera with id '" + options_.camera_id +
             "' (cameras present: " + join_ids(cameras) + ")");
      }
    }
    if (const int rc = camera_->acquire(); rc != 0) {
      fail("cannot acquire camera '" + camera_->id() +
           "': " + (rc == -EBUSY ? "in use by another process or source" : std::strerror(-rc)));
    }
    acquired_ = true;
    configure();
    allocate();
    camera_->requestCompleted.connect(this, &LibcameraFrameSource::on_request_completed);
    camera_->disconnected.connect(this, &LibcameraFrameSource::on_disconnected);
    connected_ = true;
    // A locked exposure goes with start(), so that the first frame already has it.
    std::optional<lc::ControlList> locked;
    if (options_.exposure_s > 0.0) {
      LibcameraExposure e{options_.exposure_s, std::nullopt};
      if (options_.analogue_gain > 0.0f) e.analogue_gain = options_.analogue_gain;
      try {
        locked = libcamera_exposure_controls(camera_->controls(), e, camera_->id());
      } catch (const std::exception& err) {
        fail(err.what());
      }
    }
    if (const int rc = camera_->start(locked ? &*locked : nullptr); rc != 0)
      fail(std::string("cannot start the camera: ") + std::strerror(-rc));
    started_ = true;
    exposure_.emplace(camera_->controls(), camera_->id(), std::move(locked));
    for (const auto& request : requests_) {
      if (const int rc = camera_->queueRequest(request.get()); rc != 0)
        fail(std::string("cannot queue a request: ") + std::strerror(-rc));
    }
  }

  void configure() {
    config_ = camera_->generateConfiguration({lc::StreamRole::Viewfinder});
    if (!config_ || config_->empty()) fail("the camera offers no viewfinder stream");
    lc::StreamConfiguration& sc = config_->at(0);
    const std::vector<lc::PixelFormat> offered = sc.formats().pixelformats();
    for (const KnownFormat& k : known_formats(options_.output)) {
      if (std::find(offered.begin(), offered.end(), k.format) != offered.end()) {
        sc.pixelFormat = k.format;
        break;
      }
    }
    if (options_.width > 0) {
      sc.size.width = static_cast<unsigned>(options_.width);
      sc.size.height = static_cast<unsigned>(options_.height);
    }
    if (config_->validate() == lc::CameraConfiguration::Invalid)
      fail("the camera rejects the stream configuration " + sc.toString());
    const auto& known = known_formats(options_.output);
    const auto it = std::find_if(known.begin(), known.end(),
                                 [&](const KnownFormat& k) { return k.format == sc.pixelFormat; });
    if (it == known.end()) {
      std::string list;
      for (const auto& f : offered)
        list += (list.empty() ? "" : ", ") + f.toString();
      fail("the camera delivers " + sc.pixelFormat.toString() +
           ", which tilf cannot convert (offered: " + (list.empty() ? "none" : list) + ")");
    }
    raw_format_ = it->raw;
    if (const int rc = camera_->configure(config_.get()); rc != 0)
      fail("cannot configure " + sc.toString() + ": " + std::strerror(-rc));
    stream_ = sc.stream();
    width_ = static_cast<int>(sc.size.width);
    height_ = static_cast<int>(sc.size.height);
    stride_ = sc.stride;
    info_.width = width_;
    info_.height = height_;
  }

  void allocate() {
    allocator_ = std::make_unique<lc::FrameBufferAllocator>(camera_);
    if (allocator_->allocate(stream_) < 0) fail("cannot allocate frame buffers");
    std::uint64_t cookie = 0;
    for (const std::unique_ptr<lc::FrameBuffer>& buffer : allocator_->buffers(stream_)) {
      map_buffer(*buffer);
      std::unique_ptr<lc::Request> request = camera_->createRequest(cookie++);
      if (!request) fail("cannot create a request");
      if (const int rc = request->addBuffer(stream_, buffer.get()); rc != 0)
        fail(std::string("cannot attach a buffer to a request: ") + std::strerror(-rc));
      requests_.push_back(std::move(request));
    }
    if (requests_.empty()) fail("the camera allocated no frame buffers");
  }

  // Maps each dmabuf of the buffer once (planes often share one) and records the planes.
  void map_buffer(const lc::FrameBuffer& buffer) {
    std::map<int, std::size_t> extent;  // fd -> bytes needed from offset 0
    for (const lc::FrameBuffer::Plane& p : buffer.planes())
      extent[p.fd.get()] = std::max(extent[p.fd.get()], std::size_t{p.offset} + p.length);
    std::map<int, const std::uint8_t*> base;
    for (const auto& [fd, length] : extent) {
      try {
        maps_.emplace_back(fd, length);
      } catch (const std::runtime_error& e) {
        fail(e.what());
      }
      base[fd] = maps_.back().data();
    }
    std::vector<PlaneView>& views = planes_[&buffer];
    for (const lc::FrameBuffer::Plane& p : buffer.planes())
      views.push_back({base[p.fd.get()] + p.offset, p.length});
  }

  // libcamera's thread: hand over, never block.
  void on_request_completed(lc::Request* request) {
    {
      const std::lock_guard lock(mutex_);
      completed_.push_back(request);
    }
    completed_cv_.notify_one();
  }

  void on_disconnected() {
    {
      const std::lock_guard lock(mutex_);
      disconnected_ = true;
    }
    completed_cv_.notify_one();
  }

  // A bracket's exposure (exposure_control()) rides on every request queued after it is set.
  void requeue(lc::Request* request) {
    request->reuse(lc::Request::ReuseBuffers);
    if (exposure_) request->controls().merge(exposure_->controls());
    if (const int rc = camera_->queueRequest(request); rc != 0)
      fail(std::string("cannot queue a request again: ") + std::strerror(-rc));
  }

  Frame convert(const lc::FrameBuffer& buffer) const {
    const lc::FrameMetadata& md = buffer.metadata();
    if (md.status != lc::FrameMetadata::FrameSuccess)
      fail("corrupt frame (libcamera reported a frame error)");
    const std::vector<PlaneView>& views = planes_.at(&buffer);
    const auto plane = [&](std::size_t i) {
      const std::size_t used = i < md.planes().size() && md.planes()[i].bytesused > 0
                                   ? md.planes()[i].bytesused
                                   : views[i].length;
      return std::span<const std::uint8_t>(views[i].data, std::min(used, views[i].length));
    };
    Frame f;
    f.format = options_.output;
    if (!raw_format_) {
      DecodedImage d = decode_jpeg(plane(0), options_.output);
      f.width = d.width;
      f.height = d.height;
      f.pixels = std::move(d.pixels);
      return f;
    }
    RawImage raw;
    raw.format = *raw_format_;
    raw.width = width_;
    raw.height = height_;
    raw.stride0 = stride_;
    if (raw.format == RawPixelFormat::Nv12) {
      if (views.size() >= 2) {
        raw.plane0 = plane(0);
        raw.plane1 = plane(1);
      } else {
        // Both planes in one: the UV plane follows stride * height bytes of luma.
        const std::span<const std::uint8_t> all = plane(0);
        const std::size_t luma = std::min(all.size(), stride_ * static_cast<std::size_t>(height_));
        raw.plane0 = all.first(luma);
        raw.plane1 = all.subspan(luma);
      }
      raw.stride1 = stride_;
    } else {
      raw.plane0 = plane(0);
    }
    f.width = width_;
    f.height = height_;
    f.pixels = convert_pixels(raw, options_.output);
    return f;
  }

  // Converts, then queues the request again, also when the frame is corrupt: the error is
  // reported and the stream stays usable.
  Frame deliver(lc::Request* request) {
    const lc::FrameBuffer* buffer = request->findBuffer(stream_);
    if (!buffer) fail("a completed request carries no buffer for the stream");
    std::optional<Frame> frame;
    std::string error;
    try {
      frame = convert(*buffer);
    } catch (const FrameSourceError& e) {
      error = e.what();
    } catch (const std::invalid_argument& e) {
      error = options_.uri + ": corrupt frame: " + e.what();
    }
    // The buffer's timestamp is the sensor's capture time on CLOCK_MONOTONIC.
    const auto t = static_cast<std::int64_t>(buffer->metadata().timestamp);
    // The exposure the sensor used, as the pipeline reports it (microseconds); read before the
    // request is reused.
    const std::optional<std::int32_t> exposure_us =
        request->metadata().get(lc::controls::ExposureTime);
    requeue(request);
    if (!frame) throw FrameSourceError(error);
    frame->timestamp_ns = std::max(t, last_timestamp_ + 1);
    if (exposure_us) frame->exposure_time = static_cast<double>(*exposure_us) * 1e-6;
    last_timestamp_ = frame->timestamp_ns;
    frame->sequence = sequence_++;
    return std::move(*frame);
  }

  // Idempotent teardown in libcamera's required order: stop (completes pending requests),
  // disconnect the handlers, drop requests, unmap, free buffers, release the camera.
  void shutdown() noexcept {
    if (started_) camera_->stop();
    started_ = false;
    exposure_.reset();
    if (connected_) {
      camera_->requestCompleted.disconnect(this);
      camera_->disconnected.disconnect(this);
      connected_ = false;
    }
    {
      const std::lock_guard lock(mutex_);
      completed_.clear();
    }
    requests_.clear();
    planes_.clear();
    maps_.clear();
    allocator_.reset();
    if (acquired_) camera_->release();
    acquired_ = false;
    config_.reset();
    camera_.reset();
    manager_.reset();
  }

  LibcameraSourceOptions options_;
  FrameSourceInfo info_;
  std::shared_ptr<lc::CameraManager> manager_;
  std::shared_ptr<lc::Camera> camera_;
  std::unique_ptr<lc::CameraConfiguration> config_;
  lc::Stream* stream_ = nullptr;              // owned by the camera
  std::optional<RawPixelFormat> raw_format_;  // nullopt: MJPEG
  int width_ = 0;
  int height_ = 0;
  std::size_t stride_ = 0;
  std::unique_ptr<lc::FrameBufferAllocator> allocator_;
  std::vector<MappedRegion> maps_;
  std::map<const lc::FrameBuffer*, std::vector<PlaneView>> planes_;
  std::vector<std::unique_ptr<lc::Request>> requests_;
  std::optional<LibcameraBracketExposure> exposure_;  // refers to camera_'s controls
  bool acquired_ = false;
  bool connected_ = false;
  bool started_ = false;
  std::mutex mutex_;
  std::condition_variable completed_cv_;
  std::deque<lc::Request*> completed_;  // guarded by mutex_; point into requests_
  bool disconnected_ = false;           // guarded by mutex_
  bool cancelled_ = false;              // guarded by mutex_
  std::int64_t last_timestamp_ = std::numeric_limits<std::int64_t>::min();
  std::int64_t sequence_ = 0;
};

}  // namespace

std::unique_ptr<FrameSource> open_libcamera_source(const LibcameraSourceOptions& options) {
  return std::make_unique<LibcameraFrameSource>(options);
}

}  // namespace tilf::capture
