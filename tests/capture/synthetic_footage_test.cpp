#include <gtest/gtest.h>
#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/render/scene_loader.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>

namespace tilf::capture {
namespace {

using nlohmann::json;

const std::filesystem::path kStudio =
    std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio";

TEST(Trajectory, LightsFollowStepsAndRamps) {
  const Scene scene = load_scene(kStudio / "scene.json");
  const auto tr = parse_trajectory(json::parse(R"({"fps": 10, "duration": 2,
      "start": {"lights": [{"id": "spot", "intensity": 0.5}]},
      "events": [{"t": 0.5, "light": "spot", "duration": 1.0, "position": [1, 2, 1], "intensity": 1.5},
                 {"t": 0.2, "light": "panel1", "on": false}]})"),
                                   scene);
  EXPECT_EQ(tr.frame_count(), 20);
  const auto find = [](const std::vector<Light>& ls, const std::string& id) {
    for (const auto& l : ls)
      if (l.id == id) return l;
    throw std::runtime_error(id);
  };
  const Vec3 p0 = scene.find_light("spot")->position;
  EXPECT_FLOAT_EQ(find(lights_at(scene, tr, 0.0), "spot").intensity, 0.5f);
  EXPECT_TRUE(find(lights_at(scene, tr, 0.1), "panel1").on);
  EXPECT_FALSE(find(lights_at(scene, tr, 0.2), "panel1").on);
  const Light mid = find(lights_at(scene, tr, 1.0), "spot");
  EXPECT_NEAR(mid.intensity, 1.0f, 1e-5f);
  EXPECT_NEAR(mid.position.x, 0.5f * (p0.x + 1.0f), 1e-5f);
  EXPECT_NEAR(find(lights_at(scene, tr, 1.9), "spot").position.z, 1.0f, 1e-6f);
}

TEST(Trajectory, BadFieldsAreNamed) {
  const Scene scene = load_scene(kStudio / "scene.json");
  const std::vector<std::pair<const char*, const char*>> cases = {
      {R"({"fps": 0, "duration": 1})", "fps"},
      {R"({"duration": -1})", "duration"},
      {R"({"duration": 1, "speed": 2})", "speed"},
      {R"({"duration": 1, "events": [{"t": -1, "light": "spot", "on": false}]})", "events[0].t"},
      {R"({"duration": 1, "events": [{"t": 0.9, "duration": 0.5, "light": "spot", "on": false}]})",
       "events[0].t"},
      {R"({"duration": 1, "events": [{"t": 0.1, "light": "nope", "on": false}]})",
       "events[0].light"},
      {R"({"duration": 1, "events": [{"t": 0.1, "light": "spot", "direction": [0, 0, 0]}]})",
       "events[0].direction"},
      {R"({"duration": 1, "events": [{"t": 0.1, "light": "spot"}]})", "events[0]"},
      {R"({"duration": 1, "events": [{"t": 0.1, "duration": 0.5, "light": "spot", "intensity": 2},
                                     {"t": 0.3, "light": "spot", "on": false}]})",
       "events"},
      {R"({"duration": 1, "start": {"lights": [{"id": "spot", "intensity": -1}]}})",
       "start.lights[0].intensity"},
  };
  for (const auto& [text, field] : cases) {
    try {
      parse_trajectory(json::parse(text), scene);
      ADD_FAILURE() << text << " accepted";
    } catch (const SceneError& e) {
      EXPECT_EQ(e.field(), field) << e.what();
    }
  }
}

// A tiny clip: a marker-less scene still renders, writes video + sidecars that read back.
TEST(SyntheticFootage, WritesVideoTimestampsAndTruth) {
  const Scene scene = load_scene(kStudio / "scene.json");
  const auto tr = parse_trajectory(json::parse(R"({"fps": 20, "duration": 0.2,
      "events": [{"t": 0.1, "light": "panel2", "intensity": 0.5}]})"),
                                   scene);
  MarkerMount m;
  m.light = "panel2";
  m.side = 4;
  m.cells = std::vector<std::uint8_t>(16, 255);
  for (int i : {5, 6, 9, 10})
    m.cells[i] = 0;
  m.size = 0.2f;
  m.light_offset = Vec3(0, -0.2f, 0);
  m.light_direction = Vec3(0, 1, 0);
  m.patch_offset = Vec3(0.2f, 0, 0);
  m.patch_radius = 0.05f;
  FootageSettings s;
  s.width = 64;
  s.height = 48;
  s.spp = 1;
  s.max_depth = 1;
  s.bloom = 0.5;
  s.blur_samples = 2;
  FootageRenderer r(scene, scene.cameras.at("tracker"), {m}, tr, s);
  ASSERT_EQ(r.frame_count(), 4);
  const auto a = r.render_frame(1);
  EXPECT_EQ(a, r.render_frame(1));  // seeded: the same frame bit for bit
  EXPECT_EQ(a.size(), 64u * 48u);
  const auto dir = std::filesystem::path(testing::TempDir()) / "footage-test";
  std::filesystem::create_directories(dir);
  const auto files = footage_files(dir / "clip.mkv");
  EXPECT_EQ(files.timestamps.filename(), "clip.json");
  EXPECT_EQ(write_footage(r, files, tr.fps), 4);
  EXPECT_GT(std::filesystem::file_size(files.video), 0u);
  EXPECT_EQ(read_frame_timestamps(files.timestamps).t_ns,
            (std::vector<std::int64_t>{0, 50'000'000, 100'000'000, 150'000'000}));
  const FootageTruth truth = read_footage_truth(files.truth);
  ASSERT_EQ(truth.frames.size(), 4u);
  for (const auto& l : truth.frames[2].lights) {
    if (l.id == "panel2") {
      EXPECT_FLOAT_EQ(*l.intensity, 0.5f);
    }
  }
  EXPECT_THROW(write_footage(r, files, tr.fps, "vp9"), std::invalid_argument);
}

}  // namespace
}  // namespace tilf::capture
