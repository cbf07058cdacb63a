// The committed clip (tests/data/README.md): replayed from the repository, tracked and compared
// with its ground truth. Lossy H.264 with bloom, so the bounds are those of the bloom case.
#include <gtest/gtest.h>
#include <tilf/render/scene_loader.hpp>

#include <cstdio>

#include "replay_harness.hpp"

namespace tilf::tracking::test {
namespace {

TEST(CommittedClip, TracksTheStudioClip) {
  const std::filesystem::path root(TILF_SOURCE_DIR);
  const Scene scene = load_scene(root / "deploy/scenes/studio/scene.json");
  const TrackingConfig config = load_tracking_config(root / "deploy/scenes/studio/tracking.json");
  const auto trajectory =
      capture::load_trajectory(root / "tests/data/studio_short.trajectory.json", scene);
  const ReplayReport r = replay_and_evaluate(
      capture::footage_files(root / "tests/data/studio_short.mkv"), config, scene, trajectory);
  std::printf("%s", r.text.c_str());
  EXPECT_EQ(r.frames, 45);
  EXPECT_LE(r.median_position_error_3m, 0.02);
  EXPECT_LE(r.max_intensity_error, 0.03);
  EXPECT_EQ(r.on_mismatches, 0);
  EXPECT_EQ(r.missed_events, 0);
  EXPECT_LE(r.max_latency, 2);
  EXPECT_EQ(r.false_changes, 0);
}

}  // namespace
}  // namespace tilf::tracking::test
