#pragma once
// Frame source URIs (docs/frame-sources.md), parsed into typed options before anything is
// opened, so that a bad URI is rejected with the offending field named and no device touched:
//   v4l2:///dev/video0?width=1280&height=720&fps=60&format=yuyv|mjpeg|grey
//   libcamera://<camera-id>?width=&height=&exposure_s=&gain=   (empty id or "auto": the first
//                                               camera; exposure_s: manual exposure, gain:
//                                               analogue)
//   replay://clip.mkv?timestamps=clip.json&pace=realtime|asap&loop=0|1
// Shared by all schemes: output=bgr|gray (the delivered PixelFormat). Paths and values may be
// percent-encoded (%20). Errors are FrameSourceError "<uri>: <field> must be ..., got '...'".
#include <tilf/capture/frame_source.hpp>

#include <filesystem>
#include <string>
#include <utility>
#include <vector>

namespace tilf::capture {

// scheme://path?key=value&key=value, split and percent-decoded but not interpreted.
struct FrameSourceUri {
  std::string text;    // the URI as given, for messages
  std::string scheme;  // "v4l2", "libcamera", "replay"
  std::string path;    // v4l2: device path; libcamera: camera id; replay: clip path
  std::vector<std::pair<std::string, std::string>> params;  // in order, keys unique
};

// Splits the URI; rejects an unknown scheme, an empty or duplicate key, a bad %-escape.
FrameSourceUri parse_frame_source_uri(const std::string& uri);

enum class V4l2PixelFormat { Yuyv, Mjpeg, Grey };

struct V4l2SourceOptions {
  std::string uri;
  std::string device;  // absolute path, e.g. /dev/video0
  int width = 0;       // 0: keep the driver's current size
  int height = 0;
  double fps = 0.0;  // 0: keep the driver's current rate
  V4l2PixelFormat format = V4l2PixelFormat::Yuyv;
  PixelFormat output = PixelFormat::Bgr8;  // default Gray8 for format=grey
  int buffers = 4;                         // memory-mapped driver buffers (2..32)
  int timeout_ms = 2000;                   // next() fails when no frame arrives for this long
};

struct LibcameraSourceOptions {
  std::string uri;
  std::string camera_id;  // empty: the first camera
  int width = 0;          // 0: the pipeline's default for the stream role
  int height = 0;
  PixelFormat output = PixelFormat::Bgr8;
  int timeout_ms = 2000;
  // exposure_s > 0: auto exposure off and this exposure time (and analogue_gain, when > 0),
  // checked against the camera's controls (tilf/capture/libcamera_exposure.hpp).
  double exposure_s = 0.0;
  float analogue_gain = 0.0f;
};

enum class ReplayPace { Realtime, Asap };

struct ReplaySourceOptions {
  std::string uri;
  std::filesystem::path clip;        // a video file, or a directory of PNG frames
  std::filesystem::path timestamps;  // default: default_timestamps_path(clip)
  ReplayPace pace = ReplayPace::Realtime;
  bool loop = false;
  PixelFormat output = PixelFormat::Bgr8;
};

// The sidecar looked for when timestamps= is omitted: clip.mkv -> clip.json next to it; a
// directory frames/ -> frames/timestamps.json.
std::filesystem::path default_timestamps_path(const std::filesystem::path& clip);

// Each interprets a parsed URI of its scheme (throws FrameSourceError for another scheme).
V4l2SourceOptions v4l2_options(const FrameSourceUri& uri);
LibcameraSourceOptions libcamera_options(const FrameSourceUri& uri);
ReplaySourceOptions replay_options(const FrameSourceUri& uri);

}  // namespace tilf::capture
