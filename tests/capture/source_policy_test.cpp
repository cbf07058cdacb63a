// Frame sources from the network (SourcePolicy): replay only of regular files under the media
// root, v4l2 only of V4L2 character devices, no NUL or control characters; refusals name the
// rule and say nothing about what lies outside the root. And cancel(): a waiting next() wakes.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/capture/source_policy.hpp>

#include <fcntl.h>
#include <unistd.h>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <future>
#include <string>
#include <thread>
#include <vector>

#include "open_error.hpp"

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

const fs::path kData = fs::path(TILF_SOURCE_DIR) / "tests/data";

// root/clip.mkv + root/clip.json (the committed 45-frame clip), root/sub/, and beside the root
// outside/secret.mkv, a copy of the clip: a file the policy must not open though it would work.
struct MediaRoot {
  fs::path base, root, outside;

  MediaRoot() {
    const auto* info = testing::UnitTest::GetInstance()->current_test_info();
    base = fs::path(testing::TempDir()) / (std::string("policy_") + info->name());
    fs::remove_all(base);
    root = base / "root";
    outside = base / "outside";
    fs::create_directories(root / "sub");
    fs::create_directories(outside);
    fs::copy_file(kData / "studio_short.mkv", root / "clip.mkv");
    fs::copy_file(kData / "studio_short.json", root / "clip.json");
    fs::copy_file(kData / "studio_short.mkv", outside / "secret.mkv");
    fs::copy_file(kData / "studio_short.json", outside / "secret.json");
  }
};

std::string refusal(const std::string& uri, const SourcePolicy& policy) {
  try {
    open_frame_source(uri, policy);
  } catch (const FrameSourceError& e) {
    return e.what();
  }
  return "";
}

bool has(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

TEST(SourcePolicy, ReplayWithoutAMediaRootIsRefused) {
  const MediaRoot m;
  const std::string msg = refusal("replay://" + (m.root / "clip.mkv").string(), SourcePolicy{});
  EXPECT_TRUE(has(msg, "no media root") && has(msg, "--media-root")) << msg;
  EXPECT_THROW(SourcePolicy(m.root / "clip.mkv"), std::invalid_argument);
  EXPECT_THROW(SourcePolicy(m.base / "missing"), std::invalid_argument);
}

TEST(SourcePolicy, ReplayOpensRegularFilesUnderTheRootRelativeOrAbsolute) {
  const MediaRoot m;
  const SourcePolicy policy(m.root);
  for (const std::string& uri : std::vector<std::string>{
           "replay://clip.mkv?pace=asap", "replay://sub/../clip.mkv?pace=asap&timestamps=clip.json",
           "replay://" + (m.root / "clip.mkv").string() + "?pace=asap"}) {
    const auto source = open_frame_source(uri, policy);
    ASSERT_TRUE(source->next()) << uri;
  }
}

TEST(SourcePolicy, EveryWayOutOfTheRootIsRefusedWithOneMessage) {
  const MediaRoot m;
  fs::create_directory_symlink(m.outside, m.root / "link");
  fs::create_symlink(m.outside / "secret.mkv", m.root / "alias.mkv");
  const SourcePolicy policy(m.root);
  const std::string outside = "replay path is outside the media root";
  for (const std::string& uri : std::vector<std::string>{
           "replay:///etc/passwd", "replay:///etc/no-such-file", "replay://../outside/secret.mkv",
           "replay://../../../../../etc/passwd", "replay://" + (m.outside / "secret.mkv").string(),
           "replay://" + (m.root / "../outside/secret.mkv").string(), "replay://link/secret.mkv",
           "replay://link/no-such-file.mkv", "replay://alias.mkv",
           "replay://sub/../../outside/x"}) {
    const std::string msg = refusal(uri, policy);
    EXPECT_TRUE(has(msg, outside)) << uri << " -> " << msg;
    // The same words whether or not the file exists: only the URI, then the rule.
    EXPECT_EQ(msg, uri + ": " + outside);
  }
  const std::string ts = "timestamps path is outside the media root";
  EXPECT_TRUE(has(refusal("replay://clip.mkv?timestamps=/etc/passwd", policy), ts));
  EXPECT_TRUE(has(refusal("replay://clip.mkv?timestamps=../outside/secret.json", policy), ts));
  EXPECT_TRUE(has(refusal("replay://clip.mkv?timestamps=link/secret.json", policy), ts));
}

TEST(SourcePolicy, OnlyRegularFilesNoNulNoControlCharacters) {
  const MediaRoot m;
  ASSERT_EQ(::mkfifo((m.root / "fifo.json").c_str(), 0600), 0);
  ASSERT_EQ(::mkfifo((m.root / "fifo.mkv").c_str(), 0600), 0);
  fs::copy_file(m.root / "clip.mkv", m.root / "piped.mkv");
  ASSERT_EQ(::mkfifo((m.root / "piped.json").c_str(), 0600), 0);  // its default sidecar
  const SourcePolicy policy(m.root);
  const std::string regular = "not a regular file";
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_TRUE(has(refusal("replay://sub", policy), regular));
  EXPECT_TRUE(has(refusal("replay://fifo.mkv", policy), regular));
  EXPECT_TRUE(has(refusal("replay://clip.mkv?timestamps=fifo.json", policy), regular));
  EXPECT_TRUE(has(refusal("replay://piped.mkv", policy), regular));
  EXPECT_TRUE(has(refusal("replay://clip.mkv?timestamps=sub", policy), regular));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 5s);  // a FIFO never blocks the check
  EXPECT_TRUE(has(refusal("replay://missing.mkv", policy), "no such file in the media root"));
  EXPECT_TRUE(has(refusal("replay://clip.mkv%00.txt", policy), "NUL"));
  EXPECT_TRUE(has(refusal("replay://clip.mkv?timestamps=clip.json%00", policy), "NUL"));
  EXPECT_TRUE(has(refusal(std::string("replay://clip.mkv\0x", 19), policy), "NUL"));
  EXPECT_TRUE(has(refusal("replay://clip%0a.mkv", policy), "control characters"));
  const std::string msg = refusal("replay://clip.mkv?pace=asap&timestamps=a%1bb", policy);
  EXPECT_TRUE(has(msg, "control characters")) << msg;
}

// Messages go into logs and answers: a raw control character in a URI is shown as %XX.
TEST(SourcePolicy, MessagesShowControlCharactersEscaped) {
  for (const std::string& uri :
       std::vector<std::string>{"nope\n://x", "replay://a\nb.mkv", "replay://x.mkv?pace=\x1b[2J"}) {
    const std::string msg = refusal(uri, SourcePolicy{});
    EXPECT_FALSE(msg.empty()) << uri;
    EXPECT_EQ(msg.find_first_of("\n\x1b"), std::string::npos) << msg;
    EXPECT_TRUE(has(msg, "%0A") || has(msg, "%1B")) << msg;
  }
}

TEST(SourcePolicy, SidecarErrorsDoNotQuoteTheFile) {
  const MediaRoot m;
  std::ofstream(m.root / "bad.json") << "secret-words-here";
  const std::string msg = refusal("replay://clip.mkv?timestamps=bad.json", SourcePolicy(m.root));
  EXPECT_TRUE(has(msg, "not valid JSON")) << msg;
  EXPECT_FALSE(has(msg, "secret") || has(msg, "'s'")) << msg;
}

TEST(SourcePolicy, V4l2OnlyOnV4l2CharacterDevicesWithOneMessage) {
  const MediaRoot m;
  const SourcePolicy policy(m.root);
  const std::string rule = "v4l2 device must be a V4L2 character device";
  for (const std::string& device :
       std::vector<std::string>{"/dev/null", "/dev/zero", "/dev/video97",
                                (m.root / "clip.mkv").string(), "/etc/passwd", m.root.string()}) {
    const std::string msg = refusal("v4l2://" + device, policy);
    EXPECT_TRUE(has(msg, rule)) << device << " -> " << msg;
  }
}

TEST(SourcePolicy, LibcameraTakesACameraIdNotAPath) {
  const std::string msg = refusal("libcamera:///etc/passwd", SourcePolicy{});
  EXPECT_FALSE(msg.empty());
  EXPECT_FALSE(has(msg, "root:")) << msg;
}

// The local operator's open_frame_source checks devices too, before opening them.
TEST(SourcePolicy, V4l2DeviceIsCheckedBeforeItIsOpened) {
  const std::string msg = test::open_error("v4l2:///dev/zero");
  EXPECT_TRUE(has(msg, "character device major 1")) << msg;
}

// A FIFO in place of a sidecar is refused at once (it used to block the reader for good).
TEST(FrameTimestamps, AFifoIsRefusedNotWaitedOn) {
  const MediaRoot m;
  const fs::path fifo = m.base / "ts.json";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  auto reading = std::async(std::launch::async, [&]() -> std::string {
    try {
      read_frame_timestamps(fifo);
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "";
  });
  if (reading.wait_for(5s) != std::future_status::ready) {
    ADD_FAILURE() << "reading a FIFO sidecar blocks";
    const int fd = ::open(fifo.c_str(), O_WRONLY);  // EOF for the reader, so the test ends
    ::close(fd);
  }
  EXPECT_TRUE(has(reading.get(), "not a regular file"));
}

// Sidecar frames a minute apart: cancel() wakes the pacing wait at once.
TEST(ReplayCancel, CancelWakesTheRealtimePacing) {
  const MediaRoot m;
  FrameTimestamps slow;
  for (int i = 0; i < 45; ++i)
    slow.t_ns.push_back(std::int64_t{60'000'000'000} * i);
  write_frame_timestamps(m.root / "slow.json", slow);
  const auto source = open_frame_source("replay://clip.mkv?pace=realtime&timestamps=slow.json",
                                        SourcePolicy(m.root));
  ASSERT_TRUE(source->next());
  auto second = std::async(std::launch::async, [&] { return source->next().has_value(); });
  std::this_thread::sleep_for(100ms);
  const auto t0 = std::chrono::steady_clock::now();
  source->cancel();
  ASSERT_EQ(second.wait_for(2s), std::future_status::ready) << "next() kept sleeping";
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 500ms);
  EXPECT_FALSE(second.get());
  EXPECT_FALSE(source->next());
}

}  // namespace
}  // namespace tilf::capture
