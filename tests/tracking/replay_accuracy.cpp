// Replay integration (label "accuracy", Release only): the studio's tracking config and
// trajectory rendered at 1280x720, written as FFV1, replayed, tracked and compared with the
// ground truth; once clean and once with motion blur and over-exposure bloom.
#include <gtest/gtest.h>
#include <tilf/render/scene_loader.hpp>
#include <tilf/tracking/footage_markers.hpp>

#include <cstdio>
#include <filesystem>

#include "replay_harness.hpp"

namespace tilf::tracking::test {
namespace {

const std::filesystem::path kStudio =
    std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio";

ReplayReport run(const std::string& name, const capture::FootageSettings& settings) {
  const Scene scene = load_scene(kStudio / "scene.json");
  const TrackingConfig config = load_tracking_config(kStudio / "tracking.json");
  const capture::Trajectory trajectory =
      capture::load_trajectory(kStudio / "trajectory.json", scene);
  const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / "tilf-replay";
  std::filesystem::create_directories(dir);
  const auto files = capture::footage_files(dir / (name + ".mkv"));
  capture::FootageRenderer renderer(scene, scene.cameras.at("tracker"), marker_mounts(config),
                                    trajectory, settings);
  capture::write_footage(renderer, files, trajectory.fps, "ffv1");
  ReplayReport r = replay_and_evaluate(files, config, scene, trajectory);
  std::printf("[%s]\n%s", name.c_str(), r.text.c_str());
  return r;
}

capture::FootageSettings base_settings() {
  capture::FootageSettings s;
  s.width = 1280;
  s.height = 720;
  s.spp = 1;
  s.max_depth = 2;
  s.static_background = true;  // the room's shading does not matter here; time does
  s.noise = 1.0;
  return s;
}

TEST(TrackingReplay, CleanFootageMeetsTheAccuracyTargets) {
  const ReplayReport r = run("clean", base_settings());
  EXPECT_LE(r.median_position_error_3m, 0.01);
  EXPECT_LE(r.max_intensity_error, 0.03);
  EXPECT_EQ(r.on_mismatches, 0);
  EXPECT_EQ(r.missed_events, 0);
  EXPECT_LE(r.max_latency, 2);
  EXPECT_EQ(r.false_changes, 0);
  EXPECT_EQ(r.lost_events, 0);
}

TEST(TrackingReplay, SurvivesMotionBlurAndBloom) {
  capture::FootageSettings s = base_settings();
  s.blur_samples = 4;
  s.shutter = 0.5;
  s.bloom = 0.5;
  s.bloom_radius = 6.0;
  const ReplayReport r = run("bloom", s);
  // Looser bounds, measured (see the report printed above and docs/tracking.md).
  EXPECT_LE(r.median_position_error_3m, 0.02);
  EXPECT_LE(r.max_intensity_error, 0.10);
  EXPECT_EQ(r.missed_events, 0);
  EXPECT_LE(r.max_latency, 2);
  EXPECT_LE(r.false_changes, 1);
}

}  // namespace
}  // namespace tilf::tracking::test
