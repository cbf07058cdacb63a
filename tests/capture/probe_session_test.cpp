// A capture session from replay://: brackets of simulated mirror-ball photographs with their
// exposure times in the timestamp sidecar become probes in probes.json, one by one.
#include <gtest/gtest.h>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/capture/probe_session.hpp>
#include <tilf/capture/probe_set.hpp>
#include <tilf/render/scene_loader.hpp>

#include <opencv2/imgcodecs.hpp>

#include <cstdio>
#include <filesystem>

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
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[1].find("probe 2/2"), std::string::npos) << lines[1];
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

}  // namespace
}  // namespace tilf::capture
