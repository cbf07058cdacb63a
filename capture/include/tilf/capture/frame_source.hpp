#pragma once
// Frame sources behind one interface, chosen by URI (DESIGN.md §7):
//   v4l2:///dev/videoN?width=&height=&fps=&format=yuyv|mjpeg|grey
//   libcamera://<camera-id>
//   replay://clip.mkv?timestamps=clip.json&pace=realtime|asap&loop=0|1
// Open with open_frame_source(); next() hands out frames until the stream ends; the destructor
// (or close()) releases the device. Every failure is a FrameSourceError naming the source.
// Sources from the network go through a SourcePolicy (source_policy.hpp).
#include <cstdint>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace tilf::capture {

class ExposureControl;  // exposure_lock.hpp

enum class PixelFormat { Gray8, Bgr8 };

// One captured frame: tightly packed rows (stride = width * channels), 8 bits per channel.
struct Frame {
  int width = 0;
  int height = 0;
  PixelFormat format = PixelFormat::Gray8;
  std::vector<std::uint8_t> pixels;
  std::int64_t timestamp_ns = 0;  // capture time; strictly increasing within one source
  std::int64_t sequence = 0;      // 0, 1, 2, ... in delivery order
  double exposure_time = 0.0;     // seconds, when the source knows it (replay: exposure_s); else 0
};

struct FrameSourceInfo {
  std::string uri;
  std::string kind;  // "v4l2", "libcamera", "replay"
  int width = 0;
  int height = 0;
  double fps = 0.0;  // nominal rate; 0 when unknown
};

class FrameSourceError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // The next frame, or nullopt at the end of a finite stream. Throws FrameSourceError on a
  // failure (device gone, corrupt frame, ...); after close() it returns nullopt.
  virtual std::optional<Frame> next() = 0;
  virtual void close() = 0;
  // Ends the stream from any thread: a next() waiting for a frame (replay pacing, a device's
  // timeout) wakes within milliseconds and returns nullopt, as every later call does. The only
  // member that may be called while another thread is in next(); close() still releases.
  virtual void cancel() = 0;
  virtual const FrameSourceInfo& info() const = 0;
  // Discards up to n frames without delivering or pacing them, so that a recording resumes
  // where another process left it (a session taken over by another replica); returns how many
  // it discarded (fewer at the end of the stream). A live source has no earlier frames to
  // skip: it discards none.
  virtual std::int64_t skip(std::int64_t /*n*/) { return 0; }
  // The camera's exposure when the source can change it between frames (v4l2://,
  // libcamera://: exposure and gain for a bracket), else nullptr. Owned by the source, valid
  // until close().
  virtual ExposureControl* exposure_control() { return nullptr; }
  // How many frames already queued or being exposed when the exposure changes: the next ones
  // still carry the old setting and are dropped after a change.
  virtual int frames_in_flight() const { return 0; }
};

// Parses the URI and opens the source; throws FrameSourceError naming the bad part. Opens any
// local file or device the URI names: for the process's own operator (the CLI).
std::unique_ptr<FrameSource> open_frame_source(const std::string& uri);

}  // namespace tilf::capture
