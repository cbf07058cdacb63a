#include <gtest/gtest.h>
#include <tilf/capture/frame_source_uri.hpp>

#include <string>

namespace tilf::capture {
namespace {

std::string error_of(const std::string& uri) {
  try {
    const FrameSourceUri parsed = parse_frame_source_uri(uri);
    if (parsed.scheme == "v4l2") v4l2_options(parsed);
    if (parsed.scheme == "libcamera") libcamera_options(parsed);
    if (parsed.scheme == "replay") replay_options(parsed);
  } catch (const FrameSourceError& e) {
    return e.what();
  }
  return "";
}

TEST(FrameSourceUri, SplitsSchemePathAndDecodedParams) {
  const FrameSourceUri u =
      parse_frame_source_uri("replay:///data/my%20clips/a.mkv?timestamps=t%26s.json&pace=asap");
  EXPECT_EQ(u.scheme, "replay");
  EXPECT_EQ(u.path, "/data/my clips/a.mkv");
  ASSERT_EQ(u.params.size(), 2u);
  EXPECT_EQ(u.params[0].first, "timestamps");
  EXPECT_EQ(u.params[0].second, "t&s.json");
  EXPECT_EQ(u.params[1].second, "asap");
}

TEST(FrameSourceUri, V4l2Options) {
  const V4l2SourceOptions o = v4l2_options(parse_frame_source_uri(
      "v4l2:///dev/video2?width=1280&height=720&fps=59.94&format=mjpeg&buffers=6&timeout_ms=500"));
  EXPECT_EQ(o.device, "/dev/video2");
  EXPECT_EQ(o.width, 1280);
  EXPECT_EQ(o.height, 720);
  EXPECT_DOUBLE_EQ(o.fps, 59.94);
  EXPECT_EQ(o.format, V4l2PixelFormat::Mjpeg);
  EXPECT_EQ(o.output, PixelFormat::Bgr8);
  EXPECT_EQ(o.buffers, 6);
  EXPECT_EQ(o.timeout_ms, 500);

  const V4l2SourceOptions d = v4l2_options(parse_frame_source_uri("v4l2:///dev/video0"));
  EXPECT_EQ(d.width, 0);
  EXPECT_EQ(d.fps, 0.0);
  EXPECT_EQ(d.format, V4l2PixelFormat::Yuyv);
  EXPECT_EQ(d.output, PixelFormat::Bgr8);
  // A grey camera delivers gray unless asked otherwise; a colour one can be asked for gray.
  EXPECT_EQ(v4l2_options(parse_frame_source_uri("v4l2:///dev/video0?format=grey")).output,
            PixelFormat::Gray8);
  EXPECT_EQ(v4l2_options(parse_frame_source_uri("v4l2:///dev/video0?output=gray")).output,
            PixelFormat::Gray8);
}

TEST(FrameSourceUri, LibcameraOptions) {
  EXPECT_EQ(libcamera_options(parse_frame_source_uri("libcamera://")).camera_id, "");
  EXPECT_EQ(libcamera_options(parse_frame_source_uri("libcamera://auto")).camera_id, "");
  const LibcameraSourceOptions o = libcamera_options(
      parse_frame_source_uri("libcamera:///base/soc/i2c0mux/i2c@1/imx219@10?width=640&height=480"));
  EXPECT_EQ(o.camera_id, "/base/soc/i2c0mux/i2c@1/imx219@10");
  EXPECT_EQ(o.width, 640);
  EXPECT_EQ(o.height, 480);
}

TEST(FrameSourceUri, ReplayOptions) {
  const ReplaySourceOptions d = replay_options(parse_frame_source_uri("replay://clips/a.mkv"));
  EXPECT_EQ(d.clip, "clips/a.mkv");
  EXPECT_EQ(d.timestamps, "clips/a.json");  // the sidecar next to the clip
  EXPECT_EQ(d.pace, ReplayPace::Realtime);
  EXPECT_FALSE(d.loop);
  EXPECT_EQ(d.output, PixelFormat::Bgr8);
  const ReplaySourceOptions o = replay_options(
      parse_frame_source_uri("replay://a.mkv?timestamps=/t/a.json&pace=asap&loop=1&output=gray"));
  EXPECT_EQ(o.timestamps, "/t/a.json");
  EXPECT_EQ(o.pace, ReplayPace::Asap);
  EXPECT_TRUE(o.loop);
  EXPECT_EQ(o.output, PixelFormat::Gray8);
}

TEST(FrameSourceUri, EveryErrorNamesTheUriAndTheField) {
  const struct {
    const char* uri;
    const char* expect;
  } cases[] = {
      {"clip.mkv", "not a frame source URI"},
      {"http://host/x", "unknown scheme 'http'"},
      {"replay://x.mkv?pace=fast",
       "replay://x.mkv?pace=fast: pace must be realtime or asap, got 'fast'"},
      {"replay://x.mkv?loop=2", "loop must be 0 or 1, got '2'"},
      {"replay://x.mkv?speed=2",
       "unknown parameter 'speed' for replay:// (known: timestamps, pace"},
      {"replay://x.mkv?pace", "parameter 'pace' has no value"},
      {"replay://x.mkv?=asap", "parameter with an empty name"},
      {"replay://x.mkv?pace=asap&pace=realtime", "parameter 'pace' given twice"},
      {"replay://?pace=asap", "clip path is empty"},
      {"replay://x.mkv?timestamps=", "timestamps must be a path"},
      {"replay://x.mkv?output=rgb", "output must be bgr or gray, got 'rgb'"},
      {"replay://x%zz.mkv", "path: bad percent escape at '%zz'"},
      {"replay://x.mkv?pace=as%2", "pace: bad percent escape"},
      {"v4l2://dev/video0", "device path must be absolute"},
      {"v4l2:///dev/video0?width=abc", "width must be an integer in [1, 16384], got 'abc'"},
      {"v4l2:///dev/video0?width=-5", "width must be an integer"},
      {"v4l2:///dev/video0?width=12px", "got '12px'"},
      {"v4l2:///dev/video0?height=0", "height must be an integer"},
      {"v4l2:///dev/video0?height=99999999999", "height must be an integer"},
      {"v4l2:///dev/video0?fps=fast", "fps must be a number in [0.1, 1000], got 'fast'"},
      {"v4l2:///dev/video0?fps=0", "fps must be a number"},
      {"v4l2:///dev/video0?fps=nan", "fps must be a number"},
      {"v4l2:///dev/video0?format=rgb", "format must be yuyv, mjpeg or grey, got 'rgb'"},
      {"v4l2:///dev/video0?buffers=1", "buffers must be an integer in [2, 32]"},
      {"v4l2:///dev/video0?timeout_ms=0", "timeout_ms must be an integer"},
      {"v4l2:///dev/video0?pace=asap", "unknown parameter 'pace' for v4l2://"},
      {"libcamera://cam?width=640", "width and height must be given together"},
      {"libcamera://cam?fps=30", "unknown parameter 'fps' for libcamera://"},
  };
  for (const auto& c : cases) {
    const std::string msg = error_of(c.uri);
    EXPECT_NE(msg.find(c.expect), std::string::npos) << c.uri << " -> '" << msg << "'";
    EXPECT_EQ(msg.rfind(c.uri, 0), 0u) << "message does not start with the URI: " << msg;
  }
}

TEST(FrameSourceUri, OpenRejectsBadUrisBeforeTouchingAnything) {
  EXPECT_THROW(open_frame_source("rtsp://camera/stream"), FrameSourceError);
  EXPECT_THROW(open_frame_source("v4l2:///dev/video0?format=h264"), FrameSourceError);
}

}  // namespace
}  // namespace tilf::capture
