// A capture session from replay://: brackets of simulated mirror-ball photographs with their
// exposure times in the timestamp sidecar become probes in probes.json, one by one.
#include <gtest/gtest.h>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/capture/probe_session.hpp>
#include <tilf/capture/probe_set.hpp>
#include <tilf/render/scene_loader.hpp>

#include <opencv2/imgcodecs.hpp>

#include <linux/videodev2.h>

#include <cstdio>
#include <deque>
#include <filesystem>
#include <map>

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

const std::vector<Vec3> kSessionPositions = {{-0.3f, 0.9f, -0.2f}, {0.3f, 1.1f, 0.2f}};

// Two probes' brackets of three frames as a replay folder: frame_NNN.png and timestamps.json
// with exposure_s; `frames` of them (fewer: an interrupted recording).
fs::path record_session(const std::string& name, std::size_t frames, bool with_exposures = true) {
  const fs::path dir = fs::path(testing::TempDir()) / ("session_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  const EmbreeDevice device;
  const RenderScene scene(
      device, load_scene(fs::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json"));
  const BlackIncidentLight black;
  const PathTracer tracer(scene, black);
  const SensorModel sensor;
  FrameTimestamps ts;
  for (std::size_t p = 0; p < kSessionPositions.size(); ++p) {
    MirrorBallShot shot;
    shot.centre = kSessionPositions[p];
    shot.size = 64;
    shot.spp = 4;
    const Image radiance = render_mirror_ball(tracer, shot);
    const auto times = bracket_times(metered_exposure(radiance, sensor), {-3, 0, 3});
    for (std::size_t i = 0; i < times.size() && ts.t_ns.size() < frames; ++i) {
      const Frame f = expose(radiance, times[i], sensor, p * 10 + i);
      const cv::Mat m(f.height, f.width, CV_8UC3, const_cast<std::uint8_t*>(f.pixels.data()));
      char file[32];
      std::snprintf(file, sizeof file, "frame_%03zu.png", ts.t_ns.size());
      EXPECT_TRUE(cv::imwrite((dir / file).string(), m));
      ts.t_ns.push_back(static_cast<std::int64_t>(ts.t_ns.size()) * 1'000'000'000);
      ts.exposure_s.push_back(times[i]);
    }
  }
  if (!with_exposures) ts.exposure_s.clear();
  write_frame_timestamps(dir / "timestamps.json", ts);
  return dir;
}

ProbeSessionSpec session_spec() {
  ProbeSessionSpec spec;
  spec.positions = kSessionPositions;
  spec.bracket_size = 3;
  spec.unwrap.width = 32;
  spec.unwrap.height = 16;
  spec.unwrap.circle = ball_circle(MirrorBallShot{.size = 64});
  spec.manifest.scene = "studio";
  spec.manifest.capture_region.lo = Vec3(-0.6f, 0.76f, -0.4f);
  spec.manifest.capture_region.hi = Vec3(0.6f, 1.26f, 0.4f);
  return spec;
}

TEST(ProbeSession, ReplayBracketsBecomeProbesWithMasks) {
  const fs::path rec = record_session("full", 6);
  const fs::path out = fs::path(testing::TempDir()) / "session_full_out";
  fs::remove_all(out);
  const auto source = open_frame_source("replay://" + rec.string() + "?pace=asap");
  std::vector<std::string> lines;
  const ProbeManifest m = run_probe_session(*source, session_spec(), out,
                                            [&](const std::string& l) { lines.push_back(l); });
  ASSERT_EQ(m.probes.size(), 2u);
  // One line per probe, and once a warning: the 64-pixel photographs (ball radius 29 px)
  // resolve a 32x16 probe only near its centre.
  ASSERT_EQ(lines.size(), 3u);
  EXPECT_NE(lines[1].find("resolves a 32x16 probe only to"), std::string::npos) << lines[1];
  EXPECT_NE(lines[2].find("probe 2/2"), std::string::npos) << lines[2];
  const ProbeSet set = load_probe_set(out / "probes.json");  // the ILF build's reader
  ASSERT_EQ(set.probes.size(), 2u);
  EXPECT_EQ(set.probes[1].position, kSessionPositions[1]);
  ASSERT_EQ(set.probes[0].valid.size(), 32u * 16u);
  const auto masked = std::count(set.probes[0].valid.begin(), set.probes[0].valid.end(), 0);
  EXPECT_GT(masked, 0);  // the blind spot and the camera's cone
  EXPECT_LT(masked, 32 * 16 / 4);
}

TEST(ProbeSession, AnInterruptedSessionKeepsTheProbesItFinished) {
  const fs::path rec = record_session("cut", 5);  // the second bracket lacks a frame
  const fs::path out = fs::path(testing::TempDir()) / "session_cut_out";
  fs::remove_all(out);
  const auto source = open_frame_source("replay://" + rec.string() + "?pace=asap");
  try {
    run_probe_session(*source, session_spec(), out, [](const std::string&) {});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("ended after 2 of probe 1's 3 frames"), std::string::npos)
        << e.what();
  }
  const ProbeManifest m = read_probe_manifest(out / "probes.json");
  ASSERT_EQ(m.probes.size(), 1u);
  EXPECT_TRUE(fs::exists(out / m.probes[0].image));
  EXPECT_TRUE(fs::exists(out / m.probes[0].mask));
}

TEST(ProbeSession, FramesWithoutExposureTimesAreRefused) {
  const fs::path rec = record_session("no_times", 3, false);
  const auto source = open_frame_source("replay://" + rec.string() + "?pace=asap");
  try {
    run_probe_session(*source, session_spec(), fs::path(testing::TempDir()) / "session_nt_out",
                      [](const std::string&) {});
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("frame 0 (probe 0) has no exposure time"),
              std::string::npos)
        << e.what();
  }
}

TEST(ProbeSession, ExposureTimesInTheSidecarAreValidated) {
  const fs::path dir = fs::path(testing::TempDir()) / "session_sidecar";
  fs::create_directories(dir);
  FrameTimestamps ts;
  ts.t_ns = {0, 1};
  ts.exposure_s = {0.01};
  EXPECT_THROW(write_frame_timestamps(dir / "t.json", ts), std::runtime_error);
  ts.exposure_s = {0.01, -1.0};
  EXPECT_THROW(write_frame_timestamps(dir / "t.json", ts), std::runtime_error);
  ts.exposure_s = {0.01, 0.04};
  write_frame_timestamps(dir / "t.json", ts);
  EXPECT_EQ(read_frame_timestamps(dir / "t.json").exposure_s, ts.exposure_s);
}

// A camera in memory, as a V4L2 webcam behaves: controls for manual exposure and gain, and
// `in_flight` frames queued or being exposed when a control changes, which still carry the
// old exposure. It records the exposure each delivered frame really had.
class FakeCamera final : public FrameSource, public CameraControls {
 public:
  FakeCamera(Image radiance, int in_flight)
      : radiance_(std::move(radiance)), in_flight_(in_flight) {
    ranges[V4L2_CID_EXPOSURE_AUTO] = {0, 3, 1};
    ranges[V4L2_CID_EXPOSURE_ABSOLUTE] = {1, 100000, 1};  // 100 µs .. 10 s
    ranges[V4L2_CID_GAIN] = {0, 255, 1};
    pipeline_.assign(static_cast<std::size_t>(in_flight), units_);
    info_.uri = "fake://camera";
    info_.kind = "v4l2";
  }
  std::map<std::uint32_t, ControlRange> ranges;
  std::vector<std::pair<std::uint32_t, std::int64_t>> sets;
  std::map<std::int64_t, double> exposed;  // frame sequence -> the exposure it really had (s)
  std::size_t frame_limit = SIZE_MAX;
  // As libcamera's metadata does: each frame carries the exposure it really had.
  bool reports_exposure = false;
  int claimed_in_flight = -1;  // >= 0: what frames_in_flight() says, if not the truth

  // FrameSource
  std::optional<Frame> next() override {
    if (static_cast<std::size_t>(sequence_) >= frame_limit) return std::nullopt;
    pipeline_.push_back(units_);
    const double t = static_cast<double>(pipeline_.front()) * 100e-6;
    pipeline_.pop_front();
    Frame f = expose(radiance_, t, SensorModel{}, static_cast<std::uint64_t>(sequence_));
    f.exposure_time = reports_exposure ? t : 0.0;  // a webcam does not report it
    f.sequence = sequence_++;
    f.timestamp_ns = f.sequence * 33'000'000;
    exposed[f.sequence] = t;
    return f;
  }
  void close() override {}
  void cancel() override {}
  const FrameSourceInfo& info() const override { return info_; }
  ExposureControl* exposure_control() override {
    if (!exposure_) exposure_ = exposure_through(*this);
    return exposure_.get();
  }
  int frames_in_flight() const override {
    return claimed_in_flight >= 0 ? claimed_in_flight : in_flight_;
  }

  // CameraControls
  std::optional<ControlRange> query(std::uint32_t id) override {
    const auto it = ranges.find(id);
    return it == ranges.end() ? std::nullopt : std::optional<ControlRange>(it->second);
  }
  std::optional<std::int64_t> get(std::uint32_t id) override {
    if (id == V4L2_CID_EXPOSURE_ABSOLUTE) return units_;
    if (id == V4L2_CID_EXPOSURE_AUTO) return mode_;
    return std::nullopt;  // gain: unreadable, so not set back
  }
  void set(std::uint32_t id, std::int64_t value) override {
    sets.emplace_back(id, value);
    if (id == V4L2_CID_EXPOSURE_ABSOLUTE) units_ = value;
    if (id == V4L2_CID_EXPOSURE_AUTO) mode_ = value;
  }
  std::int64_t mode() const { return mode_; }
  std::int64_t units() const { return units_; }
  std::string device() const override { return "V4L2 device /dev/fake"; }

 private:
  Image radiance_;
  int in_flight_;
  std::int64_t units_ = 333;  // auto exposure's choice before the bracket
  std::int64_t mode_ = V4L2_EXPOSURE_APERTURE_PRIORITY;
  std::deque<std::int64_t> pipeline_;
  std::int64_t sequence_ = 0;
  FrameSourceInfo info_;
  std::unique_ptr<ExposureControl> exposure_;
};

Image ball_radiance() {
  const EmbreeDevice device;
  const RenderScene scene(
      device, load_scene(fs::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json"));
  const BlackIncidentLight black;
  const PathTracer tracer(scene, black);
  MirrorBallShot shot;
  shot.centre = kSessionPositions[0];
  shot.size = 64;
  shot.spp = 4;
  return render_mirror_ball(tracer, shot);
}

// Each frame of a bracket is taken after its exposure is locked and the frames still in
// flight are dropped: the frames kept really had the exposure they are labelled with.
TEST(ControlledBracket, EachExposureIsSetThenTheFramesInFlightAreDropped) {
  FakeCamera cam(ball_radiance(), 3);
  const std::vector<double> times = {0.001, 0.004, 0.016};
  const std::vector<Frame> frames = take_controlled_bracket(cam, *cam.exposure_control(), times, 8);
  ASSERT_EQ(frames.size(), 3u);
  for (std::size_t i = 0; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].sequence, static_cast<std::int64_t>(4 * i + 3));  // 3 dropped before each
    EXPECT_DOUBLE_EQ(frames[i].exposure_time, cam.exposed.at(frames[i].sequence));
    EXPECT_NEAR(frames[i].exposure_time, times[i], 1e-9);
  }
  // Brighter with each stop pair: the frames are not the ones exposed before the change.
  const auto mean = [](const Frame& f) {
    double sum = 0.0;
    for (const std::uint8_t v : f.pixels)
      sum += v;
    return sum / static_cast<double>(f.pixels.size());
  };
  EXPECT_LT(mean(frames[0]), mean(frames[1]));
  EXPECT_LT(mean(frames[1]), mean(frames[2]));
  const std::vector<std::pair<std::uint32_t, std::int64_t>> expected = {
      {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL},
      {V4L2_CID_EXPOSURE_ABSOLUTE, 10},
      {V4L2_CID_GAIN, 8},
      {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL},
      {V4L2_CID_EXPOSURE_ABSOLUTE, 40},
      {V4L2_CID_GAIN, 8},
      {V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL},
      {V4L2_CID_EXPOSURE_ABSOLUTE, 160},
      {V4L2_CID_GAIN, 8}};
  EXPECT_EQ(cam.sets, expected);
}

// A camera that reports each frame's exposure (libcamera) but applies a change later than
// frames_in_flight() says: frames are dropped until one reports the exposure set; one that
// never applies it is an error naming the camera.
TEST(ControlledBracket, FramesReportingAnotherExposureAreDropped) {
  FakeCamera cam(Image(8, 8, Rgb(0.1f)), 4);
  cam.reports_exposure = true;
  cam.claimed_in_flight = 1;
  const std::vector<double> times = {0.001, 0.004};
  const std::vector<Frame> frames =
      take_controlled_bracket(cam, *cam.exposure_control(), times, {});
  ASSERT_EQ(frames.size(), 2u);
  for (std::size_t i = 0; i < frames.size(); ++i)
    EXPECT_NEAR(cam.exposed.at(frames[i].sequence), times[i], 1e-9) << i;
  EXPECT_EQ(frames[0].sequence, 4);  // 1 dropped as claimed, 3 more that reported 0.0333 s
  FakeCamera stuck(Image(8, 8, Rgb(0.1f)), 2 + kMaxLateFrames);
  stuck.reports_exposure = true;
  stuck.claimed_in_flight = 1;
  try {
    take_controlled_bracket(stuck, *stuck.exposure_control(), times, {});
    FAIL() << "no error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("V4L2 device /dev/fake: 10 frames after setting the "
                                         "exposure to 0.001000 s, the camera still reports "
                                         "0.033300 s"),
              std::string::npos)
        << e.what();
  }
}

// tilf capture probes --exposure: the session sets each bracket frame's exposure through the
// source's controls and merges the frames with the exposures set.
TEST(ProbeSession, ASourceWithControlsHasEachExposureSet) {
  const Image radiance = ball_radiance();
  ProbeSessionSpec spec = session_spec();
  spec.exposure_0ev = metered_exposure(radiance, SensorModel{});
  spec.bracket_ev = {-3, 0, 3};
  const fs::path out = fs::path(testing::TempDir()) / "session_controls_out";
  fs::remove_all(out);
  FakeCamera cam(radiance, 2);
  std::vector<std::string> lines;
  const ProbeManifest m =
      run_probe_session(cam, spec, out, [&](const std::string& l) { lines.push_back(l); });
  ASSERT_EQ(m.probes.size(), 2u);
  EXPECT_EQ(cam.exposed.size(), 2u * 3u * 3u);  // two dropped per frame kept
  // The camera is left as the session found it: auto exposure at its own choice.
  EXPECT_EQ(cam.mode(), V4L2_EXPOSURE_APERTURE_PRIORITY);
  EXPECT_EQ(cam.units(), 333);
  const ProbeSet set = load_probe_set(out / "probes.json");
  ASSERT_EQ(set.probes.size(), 2u);
  ASSERT_EQ(set.probes[0].valid.size(), 32u * 16u);
  // The same bracket from replay:// (exposures from its sidecar) gives the same probe: within
  // the sensor noise of different frames.
  const fs::path rec = record_session("controls_ref", 6);
  const fs::path ref_out = fs::path(testing::TempDir()) / "session_controls_ref_out";
  fs::remove_all(ref_out);
  const auto replay = open_frame_source("replay://" + rec.string() + "?pace=asap");
  run_probe_session(*replay, session_spec(), ref_out, [](const std::string&) {});
  const ProbeSet ref = load_probe_set(ref_out / "probes.json");
  double diff = 0.0, sum = 0.0;
  for (std::size_t q = 0; q < ref.probes[0].image.size(); ++q) {
    if (!ref.probes[0].valid[q]) continue;
    diff += luminance(glm::abs(set.probes[0].image.pixels[q] - ref.probes[0].image.pixels[q]));
    sum += luminance(ref.probes[0].image.pixels[q]);
  }
  ASSERT_GT(sum, 0.0);
  std::printf("exposures set through the controls against replay's: relative L1 %.4f\n",
              diff / sum);
  EXPECT_LT(diff / sum, 0.1);
}

TEST(ProbeSession, ExposureControlErrorsNameTheControlAndTheSource) {
  ProbeSessionSpec spec = session_spec();
  spec.exposure_0ev = 0.01;
  spec.bracket_ev = {-2, 0, 2};
  spec.gain = 4;
  const fs::path out = fs::path(testing::TempDir()) / "session_controls_err";
  fs::remove_all(out);
  const auto error = [&](FrameSource& src) {
    try {
      run_probe_session(src, spec, out, [](const std::string&) {});
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("(no error)");
  };
  FakeCamera no_gain(Image(8, 8), 1);
  no_gain.ranges.erase(V4L2_CID_GAIN);
  EXPECT_NE(error(no_gain).find("probe 0: V4L2 device /dev/fake has no 'gain' control"),
            std::string::npos)
      << error(no_gain);
  EXPECT_TRUE(no_gain.sets.empty());  // nothing changed on the camera
  EXPECT_FALSE(fs::exists(out / "probes.json"));
  FakeCamera manual_only(Image(8, 8), 1);
  manual_only.ranges[V4L2_CID_EXPOSURE_ABSOLUTE] = {1, 50, 1};  // up to 5 ms
  EXPECT_NE(error(manual_only).find("outside its 'exposure, absolute' range [1, 50]"),
            std::string::npos)
      << error(manual_only);
  FakeCamera ends(Image(8, 8), 1);
  ends.frame_limit = 3;
  EXPECT_NE(error(ends).find("fake://camera: the source ended after 1 of a bracket's 3 frames"),
            std::string::npos)
      << error(ends);
  EXPECT_EQ(ends.mode(), V4L2_EXPOSURE_APERTURE_PRIORITY);  // set back after the error too
  EXPECT_EQ(ends.units(), 333);
  spec.bracket_ev = {0, 2};
  FakeCamera fine(Image(8, 8), 1);
  EXPECT_NE(error(fine).find("the bracket has 2 stops for 3 frames"), std::string::npos);
  // A source without controls cannot take --exposure.
  const fs::path rec = record_session("controls_none", 3);
  const auto replay = open_frame_source("replay://" + rec.string() + "?pace=asap");
  spec.bracket_ev = {-2, 0, 2};
  EXPECT_NE(error(*replay).find("--exposure needs a source whose camera's exposure can be set"),
            std::string::npos)
      << error(*replay);
}

}  // namespace
}  // namespace tilf::capture
