// replay:// — a recorded clip (video file or directory of PNG frames) with its timestamp
// sidecar, delivered as if a camera produced it. Every inconsistency between the frames and
// the sidecar is an error: a replay that silently drops frames would make tracking tests lie.
#include <tilf/capture/frame_timestamps.hpp>

#include "frame_source_openers.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <optional>
#include <vector>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

bool is_png(const fs::path& p) {
  std::string ext = p.extension().string();
  std::transform(ext.begin(), ext.end(), ext.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return ext == ".png";
}

class ReplayFrameSource final : public FrameSource {
 public:
  explicit ReplayFrameSource(const ReplaySourceOptions& options) : options_(options) {
    std::error_code ec;
    if (!fs::exists(options.clip, ec)) fail("clip '" + options.clip.string() + "' does not exist");
    if (!fs::exists(options.timestamps, ec)) {
      fail("timestamp sidecar '" + options.timestamps.string() +
           "' does not exist (pass timestamps=<file>, or put " +
           default_timestamps_path(options.clip).filename().string() + " next to the clip)");
    }
    try {
      FrameTimestamps ts = read_frame_timestamps(options.timestamps);
      timestamps_ = std::move(ts.t_ns);
      exposures_ = std::move(ts.exposure_s);
    } catch (const std::runtime_error& e) {
      fail(std::string("timestamps: ") + e.what());
    }
    const std::size_t n = timestamps_.size();
    if (fs::is_directory(options.clip, ec)) {
      for (const auto& entry : fs::directory_iterator(options.clip, ec))
        if (entry.is_regular_file() && is_png(entry.path())) pngs_.push_back(entry.path());
      if (ec) fail("cannot list '" + options.clip.string() + "': " + ec.message());
      std::sort(pngs_.begin(), pngs_.end());
      if (pngs_.empty()) fail("directory '" + options.clip.string() + "' holds no .png frames");
      if (pngs_.size() != n) {
        fail("directory holds " + std::to_string(pngs_.size()) + " PNG frames, timestamps list " +
             std::to_string(n));
      }
    } else {
      open_video();
    }
    // Decode the first frame now: a clip that cannot produce one fails at open, not later.
    pending_ = read_frame();
    info_.uri = options.uri;
    info_.kind = "replay";
    info_.width = width_;
    info_.height = height_;
    if (n > 1) {
      info_.fps = static_cast<double>(n - 1) * 1e9 /
                  static_cast<double>(timestamps_.back() - timestamps_.front());
    }
    // One loop pass lasts the clip plus one frame interval (one second for a single frame),
    // so timestamps keep increasing across the wrap.
    const std::int64_t interval =
        n > 1 ? timestamps_[n - 1] - timestamps_[n - 2] : std::int64_t{1'000'000'000};
    period_ = timestamps_.back() - timestamps_.front() + interval;
  }

  std::optional<Frame> next() override {
    if (closed_ || finished_ || cancelled()) return std::nullopt;
    if (!failure_.empty()) throw FrameSourceError(failure_);
    try {
      return next_frame();
    } catch (const FrameSourceError& e) {
      failure_ = e.what();  // the stream is broken from here on; say so on every call
      throw;
    }
  }

  std::int64_t skip(std::int64_t n) override {
    std::int64_t skipped = 0;
    while (skipped < n && !closed_ && !finished_ && !cancelled()) {
      if (!failure_.empty()) throw FrameSourceError(failure_);
      try {
        if (!unpaced_frame()) break;
      } catch (const FrameSourceError& e) {
        failure_ = e.what();
        throw;
      }
      ++skipped;
    }
    return skipped;
  }

  void close() override {
    closed_ = true;
    video_.reset();
    pending_.reset();
  }

  void cancel() override {
    {
      const std::lock_guard lock(cancel_mutex_);
      cancelled_ = true;
    }
    cancel_cv_.notify_all();
  }

  const FrameSourceInfo& info() const override { return info_; }

 private:
  bool cancelled() const {
    const std::lock_guard lock(cancel_mutex_);
    return cancelled_;
  }

  // Sleeps until the deadline; true if cancel() came first (a sidecar may space its frames
  // by minutes, and stopping must not wait for that).
  bool cancelled_before(std::chrono::steady_clock::time_point deadline) const {
    std::unique_lock lock(cancel_mutex_);
    return cancel_cv_.wait_until(lock, deadline, [&] { return cancelled_; });
  }

  [[noreturn]] void fail(const std::string& what) const {
    throw FrameSourceError(options_.uri + ": " + what);
  }

  void open_video() {
    video_.emplace(options_.clip.string(), cv::CAP_FFMPEG);
    if (!video_->isOpened())
      fail("cannot open '" + options_.clip.string() + "' as a video (unknown format or corrupt)");
  }

  std::optional<Frame> next_frame() {
    std::optional<Frame> frame = unpaced_frame();
    if (frame && options_.pace == ReplayPace::Realtime) {
      // Deliver at the sidecar's spacing from the first delivery on; a slow consumer is not
      // made up for by bursts, it just gets the frames late.
      const auto now = std::chrono::steady_clock::now();
      if (!started_) {
        started_ = true;
        start_ = now;
        first_t_ns_ = frame->timestamp_ns;
      } else if (cancelled_before(start_ +
                                  std::chrono::nanoseconds(frame->timestamp_ns - first_t_ns_))) {
        return std::nullopt;
      }
    }
    return frame;
  }

  // The next frame of the clip (looping as asked), or nullopt at its end.
  std::optional<Frame> unpaced_frame() {
    const std::size_t n = timestamps_.size();
    if (index_ == n) {
      // A longer video than its sidecar is as wrong as a shorter one.
      if (video_) {
        cv::Mat extra;
        if (video_->read(extra))
          fail("video has more frames than the " + std::to_string(n) + " timestamps list");
      }
      if (!options_.loop) {
        finished_ = true;
        return std::nullopt;
      }
      index_ = 0;
      loop_offset_ += period_;
      // Reopening is exact for every codec; seeking to frame 0 is not.
      if (video_) open_video();
    }
    Frame frame = pending_ ? std::move(*pending_) : read_frame();
    pending_.reset();
    frame.timestamp_ns = timestamps_[index_] + loop_offset_;
    frame.sequence = sequence_++;
    if (!exposures_.empty()) frame.exposure_time = exposures_[index_];
    ++index_;
    return frame;
  }

  // The frame at index_ of the current pass, converted to the output format.
  Frame read_frame() {
    cv::Mat img;
    if (video_) {
      if (!video_->read(img) || img.empty()) {
        fail("video ended after " + std::to_string(index_) + " frames, timestamps list " +
             std::to_string(timestamps_.size()));
      }
    } else {
      img = cv::imread(pngs_[index_].string(), cv::IMREAD_UNCHANGED);
      if (img.empty()) {
        fail("frame " + std::to_string(index_) + " (" + pngs_[index_].filename().string() +
             ") does not decode");
      }
    }
    const std::string which = "frame " + std::to_string(index_);
    if (img.depth() != CV_8U) fail(which + ": only 8-bit frames are supported");
    cv::Mat out;
    const bool bgr = options_.output == PixelFormat::Bgr8;
    switch (img.channels()) {
      case 1:
        if (bgr)
          cv::cvtColor(img, out, cv::COLOR_GRAY2BGR);
        else
          out = img;
        break;
      case 3:
        if (bgr)
          out = img;
        else
          cv::cvtColor(img, out, cv::COLOR_BGR2GRAY);
        break;
      case 4:
        cv::cvtColor(img, out, bgr ? cv::COLOR_BGRA2BGR : cv::COLOR_BGRA2GRAY);
        break;
      default:
        fail(which + ": " + std::to_string(img.channels()) + " channels are not supported");
    }
    if (width_ == 0) {
      width_ = out.cols;
      height_ = out.rows;
    } else if (out.cols != width_ || out.rows != height_) {
      fail(which + " is " + std::to_string(out.cols) + "x" + std::to_string(out.rows) +
           ", the first frame was " + std::to_string(width_) + "x" + std::to_string(height_));
    }
    Frame f;
    f.width = out.cols;
    f.height = out.rows;
    f.format = options_.output;
    const std::size_t row = static_cast<std::size_t>(out.cols) * out.elemSize();
    f.pixels.resize(row * out.rows);
    for (int y = 0; y < out.rows; ++y)
      std::copy_n(out.ptr<std::uint8_t>(y), row, f.pixels.data() + row * y);
    return f;
  }

  ReplaySourceOptions options_;
  FrameSourceInfo info_;
  std::vector<std::int64_t> timestamps_;
  std::vector<fs::path> pngs_;  // the frames of a PNG directory, in name order
  std::optional<cv::VideoCapture> video_;
  std::optional<Frame> pending_;  // decoded at open, delivered first
  int width_ = 0;
  int height_ = 0;
  std::size_t index_ = 0;  // next frame within the current pass
  std::int64_t loop_offset_ = 0;
  std::int64_t period_ = 0;
  std::int64_t sequence_ = 0;
  std::vector<double> exposures_;  // per frame, or empty
  bool started_ = false;
  std::chrono::steady_clock::time_point start_;
  std::int64_t first_t_ns_ = 0;
  bool finished_ = false;
  bool closed_ = false;
  std::string failure_;
  mutable std::mutex cancel_mutex_;
  mutable std::condition_variable cancel_cv_;
  bool cancelled_ = false;  // guarded by cancel_mutex_
};

}  // namespace

std::unique_ptr<FrameSource> open_replay_source(const ReplaySourceOptions& options) {
  return std::make_unique<ReplayFrameSource>(options);
}

}  // namespace tilf::capture
