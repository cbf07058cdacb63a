#include <gtest/gtest.h>

#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/frame_timestamps.hpp>
#include "open_error.hpp"

#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

constexpr int kW = 64;
constexpr int kH = 48;

// A fresh directory per test, so tests never see each other's files.
fs::path test_dir() {
  const auto* info = testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(testing::TempDir()) / (std::string("replay_") + info->name());
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

// Every pixel differs between frames and from its neighbours, so a swapped, repeated or
// shifted frame cannot pass as the right one.
std::vector<cv::Mat> make_frames(int n) {
  std::vector<cv::Mat> frames;
  for (int i = 0; i < n; ++i) {
    cv::Mat m(kH, kW, CV_8UC3);
    for (int y = 0; y < kH; ++y)
      for (int x = 0; x < kW; ++x)
        for (int c = 0; c < 3; ++c)
          m.at<cv::Vec3b>(y, x)[c] = static_cast<std::uint8_t>(x * 7 + y * 13 + i * 31 + c * 85);
    frames.push_back(m);
  }
  return frames;
}

// Irregular spacing (20, 21, 22 ms, ...) so that evenly spaced output would be caught.
FrameTimestamps make_timestamps(int n, std::int64_t step_ns = 20'000'000) {
  FrameTimestamps ts;
  for (int i = 0; i < n; ++i)
    ts.t_ns.push_back(5'000'000'000 + i * step_ns + (i % 3) * 1'000'000);
  return ts;
}

void write_clip(const fs::path& path, const std::vector<cv::Mat>& frames) {
  cv::VideoWriter writer(path.string(), cv::CAP_FFMPEG, cv::VideoWriter::fourcc('F', 'F', 'V', '1'),
                         30.0, cv::Size(kW, kH), true);
  ASSERT_TRUE(writer.isOpened());
  for (const cv::Mat& f : frames)
    writer.write(f);
}

// clip.mkv with `frames` frames and clip.json listing `listed` timestamps.
fs::path make_clip(const fs::path& dir, int frames, int listed, std::int64_t step_ns = 20'000'000) {
  const fs::path clip = dir / "clip.mkv";
  write_clip(clip, make_frames(frames));
  write_frame_timestamps(dir / "clip.json", make_timestamps(listed, step_ns));
  return clip;
}

bool same_pixels(const Frame& f, const cv::Mat& m) {
  return f.width == m.cols && f.height == m.rows && f.pixels.size() == m.total() * m.elemSize() &&
         std::equal(f.pixels.begin(), f.pixels.end(), m.data);
}

using test::open_error;

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

TEST(ReplayFrameSource, DeliversEveryFramePixelExactAtTheSidecarTimestamps) {
  const fs::path dir = test_dir();
  const fs::path clip = make_clip(dir, 12, 12);
  const auto frames = make_frames(12);
  const auto ts = make_timestamps(12);
  const std::string uri =
      "replay://" + clip.string() + "?timestamps=" + (dir / "clip.json").string() + "&pace=asap";
  auto source = open_frame_source(uri);
  EXPECT_EQ(source->info().kind, "replay");
  EXPECT_EQ(source->info().uri, uri);
  EXPECT_EQ(source->info().width, kW);
  EXPECT_EQ(source->info().height, kH);
  EXPECT_NEAR(source->info().fps, 11.0 * 1e9 / double(ts.t_ns.back() - ts.t_ns.front()), 1e-9);
  for (int i = 0; i < 12; ++i) {
    const auto f = source->next();
    ASSERT_TRUE(f) << "frame " << i;
    EXPECT_EQ(f->format, PixelFormat::Bgr8);
    EXPECT_TRUE(same_pixels(*f, frames[i])) << "frame " << i;
    EXPECT_EQ(f->timestamp_ns, ts.t_ns[i]);
    EXPECT_EQ(f->sequence, i);
  }
  EXPECT_FALSE(source->next());
  EXPECT_FALSE(source->next());
}

TEST(ReplayFrameSource, FindsTheSidecarNextToTheClipAndConvertsToGray) {
  const fs::path dir = test_dir();
  const fs::path clip = make_clip(dir, 4, 4);
  auto source = open_frame_source("replay://" + clip.string() + "?pace=asap&output=gray");
  const auto frames = make_frames(4);
  for (int i = 0; i < 4; ++i) {
    const auto f = source->next();
    ASSERT_TRUE(f);
    EXPECT_EQ(f->format, PixelFormat::Gray8);
    cv::Mat gray;
    cv::cvtColor(frames[i], gray, cv::COLOR_BGR2GRAY);
    EXPECT_TRUE(same_pixels(*f, gray)) << "frame " << i;
  }
  EXPECT_FALSE(source->next());
}

TEST(ReplayFrameSource, AsapIsFastAndRealtimeTakesTheClipDuration) {
  const fs::path dir = test_dir();
  // 8 frames, 40 ms apart: about 0.3 s of clip.
  const fs::path clip = make_clip(dir, 8, 8, 40'000'000);
  const auto ts = make_timestamps(8, 40'000'000);
  const double duration = double(ts.t_ns.back() - ts.t_ns.front()) * 1e-9;

  auto t0 = std::chrono::steady_clock::now();
  auto fast = open_frame_source("replay://" + clip.string() + "?pace=asap");
  while (fast->next()) {
  }
  EXPECT_LT(seconds_since(t0), duration * 0.5 + 2.0);  // loose: only "does not sleep"

  auto slow = open_frame_source("replay://" + clip.string() + "?pace=realtime");
  t0 = std::chrono::steady_clock::now();
  int n = 0;
  while (slow->next())
    ++n;
  EXPECT_EQ(n, 8);
  EXPECT_GE(seconds_since(t0), 0.8 * duration);
}

TEST(ReplayFrameSource, SkipDiscardsFramesWithoutPacingThemAndStopsAtTheEnd) {
  const fs::path dir = test_dir();
  // 10 frames 200 ms apart: skipping 6 at that pace would take over a second.
  const fs::path clip = make_clip(dir, 10, 10, 200'000'000);
  const auto frames = make_frames(10);
  const auto ts = make_timestamps(10, 200'000'000);
  auto source = open_frame_source("replay://" + clip.string() + "?pace=realtime");
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_EQ(source->skip(6), 6);
  const auto f = source->next();
  EXPECT_LT(seconds_since(t0), 0.5);
  ASSERT_TRUE(f);
  EXPECT_TRUE(same_pixels(*f, frames[6]));
  EXPECT_EQ(f->timestamp_ns, ts.t_ns[6]);
  EXPECT_EQ(f->sequence, 6);
  EXPECT_EQ(source->skip(10), 3);  // frames 7, 8, 9: the end
  EXPECT_FALSE(source->next());
}

TEST(ReplayFrameSource, LoopKeepsTimestampsIncreasingAcrossTheWrap) {
  const fs::path dir = test_dir();
  const fs::path clip = make_clip(dir, 5, 5);
  const auto frames = make_frames(5);
  const auto ts = make_timestamps(5);
  auto source = open_frame_source("replay://" + clip.string() + "?pace=asap&loop=1");
  const std::int64_t period = ts.t_ns[4] - ts.t_ns[0] + (ts.t_ns[4] - ts.t_ns[3]);
  std::int64_t last = 0;
  for (int i = 0; i < 13; ++i) {
    const auto f = source->next();
    ASSERT_TRUE(f) << "frame " << i;
    if (i > 0) {
      EXPECT_GT(f->timestamp_ns, last) << "frame " << i;
    }
    last = f->timestamp_ns;
    EXPECT_EQ(f->timestamp_ns, ts.t_ns[i % 5] + (i / 5) * period) << "frame " << i;
    EXPECT_EQ(f->sequence, i);
    EXPECT_TRUE(same_pixels(*f, frames[i % 5])) << "frame " << i;
  }
  source->close();
  EXPECT_FALSE(source->next());
}

TEST(ReplayFrameSource, PngDirectory) {
  const fs::path dir = test_dir() / "frames";
  fs::create_directories(dir);
  const auto frames = make_frames(3);
  for (int i = 0; i < 3; ++i) {
    char name[16];
    std::snprintf(name, sizeof name, "%04d.png", i);
    ASSERT_TRUE(cv::imwrite((dir / name).string(), frames[i]));
  }
  std::ofstream(dir / "notes.txt") << "ignored: not a .png";
  write_frame_timestamps(dir / "timestamps.json", make_timestamps(3));
  auto source = open_frame_source("replay://" + dir.string() + "?pace=asap");
  for (int i = 0; i < 3; ++i) {
    const auto f = source->next();
    ASSERT_TRUE(f);
    EXPECT_TRUE(same_pixels(*f, frames[i])) << "frame " << i;
    EXPECT_EQ(f->timestamp_ns, make_timestamps(3).t_ns[i]);
  }
  EXPECT_FALSE(source->next());

  write_frame_timestamps(dir / "timestamps.json", make_timestamps(4));
  EXPECT_NE(open_error("replay://" + dir.string()).find("holds 3 PNG frames, timestamps list 4"),
            std::string::npos);
  std::ofstream(dir / "0001.png", std::ios::trunc) << "not a png";
  write_frame_timestamps(dir / "timestamps.json", make_timestamps(3));
  auto broken = open_frame_source("replay://" + dir.string() + "?pace=asap");
  ASSERT_TRUE(broken->next());
  try {
    broken->next();
    FAIL() << "a corrupt PNG was delivered";
  } catch (const FrameSourceError& e) {
    EXPECT_NE(std::string(e.what()).find("frame 1 (0001.png) does not decode"), std::string::npos)
        << e.what();
  }
}

TEST(ReplayFrameSource, MissingClipOrSidecarIsAClearError) {
  const fs::path dir = test_dir();
  EXPECT_NE(open_error("replay://" + (dir / "nope.mkv").string()).find("does not exist"),
            std::string::npos);
  write_clip(dir / "clip.mkv", make_frames(2));
  const std::string msg = open_error("replay://" + (dir / "clip.mkv").string());
  EXPECT_NE(msg.find("timestamp sidecar '" + (dir / "clip.json").string() + "' does not exist"),
            std::string::npos)
      << msg;
  std::ofstream(dir / "other.json") << "{";
  EXPECT_NE(open_error("replay://" + (dir / "clip.mkv").string() +
                       "?timestamps=" + (dir / "other.json").string())
                .find("not valid JSON"),
            std::string::npos);
}

TEST(ReplayFrameSource, NonIncreasingSidecarIsRejected) {
  const fs::path dir = test_dir();
  write_clip(dir / "clip.mkv", make_frames(3));
  std::ofstream(dir / "clip.json")
      << R"({"format": "tilf-frame-timestamps", "version": 1, "t_ns": [100, 200, 150]})";
  const std::string msg = open_error("replay://" + (dir / "clip.mkv").string());
  EXPECT_NE(msg.find("strictly increasing"), std::string::npos) << msg;
  EXPECT_NE(msg.find("t_ns[2]"), std::string::npos) << msg;
}

TEST(ReplayFrameSource, VideoShorterThanTheSidecarIsReported) {
  const fs::path dir = test_dir();
  const fs::path clip = make_clip(dir, 10, 15);
  auto source = open_frame_source("replay://" + clip.string() + "?pace=asap");
  for (int i = 0; i < 10; ++i)
    ASSERT_TRUE(source->next());
  for (int attempt = 0; attempt < 2; ++attempt) {  // and it stays reported
    try {
      source->next();
      FAIL() << "a short video ended silently";
    } catch (const FrameSourceError& e) {
      EXPECT_EQ(std::string(e.what()), "replay://" + clip.string() +
                                           "?pace=asap: video ended after 10 frames, "
                                           "timestamps list 15");
    }
  }
}

TEST(ReplayFrameSource, VideoLongerThanTheSidecarIsReported) {
  const fs::path dir = test_dir();
  const fs::path clip = make_clip(dir, 10, 8);
  auto source = open_frame_source("replay://" + clip.string() + "?pace=asap");
  for (int i = 0; i < 8; ++i)
    ASSERT_TRUE(source->next());
  EXPECT_THROW(source->next(), FrameSourceError);
}

TEST(ReplayFrameSource, TruncatedVideoIsNeverASilentlyShortStream) {
  const fs::path dir = test_dir();
  const fs::path clip = make_clip(dir, 60, 60);
  fs::resize_file(clip, fs::file_size(clip) / 2);
  int delivered = 0;
  bool reported = false;
  try {
    auto source = open_frame_source("replay://" + clip.string() + "?pace=asap");
    while (source->next())
      ++delivered;
  } catch (const FrameSourceError& e) {
    reported = true;
    EXPECT_NE(std::string(e.what()).find(clip.string()), std::string::npos) << e.what();
  }
  EXPECT_TRUE(reported) << "the stream ended normally after " << delivered << " frames";
  EXPECT_LT(delivered, 60);
}

TEST(ReplayFrameSource, NotAVideoIsAnErrorAtOpen) {
  const fs::path dir = test_dir();
  std::ofstream(dir / "clip.mkv") << "this is not a video";
  write_frame_timestamps(dir / "clip.json", make_timestamps(2));
  EXPECT_FALSE(open_error("replay://" + (dir / "clip.mkv").string()).empty());
}

}  // namespace
}  // namespace tilf::capture
