#include <gtest/gtest.h>
#include <tilf/tracking/tracking_config.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>
#include <functional>

namespace tilf::tracking {
namespace {

using nlohmann::json;

json valid() {
  return json::parse(R"({
    "camera": {"width": 640, "height": 480, "fx": 500, "fy": 500, "cx": 319.5, "cy": 239.5,
               "distortion": [0.01, 0, 0, 0, 0],
               "position": [0, 1, 3], "look_at": [0, 1, 0], "exposure": 2.0},
    "detector": {"family": "tag36h11", "min_decision_margin": 25},
    "marker_size": 0.2,
    "markers": [{"id": 3, "light": "spot", "light_offset": [0, -0.2, 0],
                 "light_direction": [0, 2, 0], "brightness": {"offset": [0.2, 0, 0], "radius": 0.04}}],
    "thresholds": {"position": 0.03, "confirm_frames": 2}
  })");
}

TEST(TrackingConfig, ParsesTheBundledStudioConfig) {
  const auto cfg = load_tracking_config(std::filesystem::path(TILF_SOURCE_DIR) /
                                        "deploy/scenes/studio/tracking.json");
  EXPECT_EQ(cfg.markers.size(), 3u);
  EXPECT_EQ(cfg.camera.intrinsics.width, 1280);
  ASSERT_NE(cfg.find_marker(2), nullptr);
  EXPECT_EQ(cfg.find_marker(2)->light, "spot");
}

TEST(TrackingConfig, ReadsValuesAndDefaults) {
  const auto cfg = parse_tracking_config(valid());
  EXPECT_DOUBLE_EQ(cfg.camera.exposure, 2.0);
  EXPECT_DOUBLE_EQ(cfg.camera.intrinsics.distortion[0], 0.01);
  EXPECT_FLOAT_EQ(cfg.markers[0].size, 0.2f);
  EXPECT_FLOAT_EQ(cfg.markers[0].light_direction.y, 1.0f);  // normalised
  EXPECT_FLOAT_EQ(cfg.thresholds.position, 0.03f);
  EXPECT_FLOAT_EQ(cfg.thresholds.direction_deg, 3.0f);  // default
  EXPECT_FLOAT_EQ(cfg.detector.min_decision_margin, 25.0f);
  // Looking down -Z from z = 3: camera z (forward) is scene -Z, camera y (down) is scene -Y.
  EXPECT_NEAR(cfg.camera.pose.world_from_camera[2].z, -1.0, 1e-9);
  EXPECT_NEAR(cfg.camera.pose.world_from_camera[1].y, -1.0, 1e-9);
}

struct BadCase {
  const char* field;
  std::function<void(json&)> edit;
};

TEST(TrackingConfig, EachBadFieldIsNamed) {
  const std::vector<BadCase> cases = {
      {"camera", [](json& j) { j.erase("camera"); }},
      {"camera.fx", [](json& j) { j["camera"]["fx"] = 0; }},
      {"camera.width", [](json& j) { j["camera"]["width"] = 12.5; }},
      {"camera.cx", [](json& j) { j["camera"]["cx"] = 700; }},
      {"camera.distortion[1]", [](json& j) { j["camera"]["distortion"][1] = "x"; }},
      {"camera.distortion",
       [](json& j) {
         j["camera"]["distortion"] = json::array({0, 0, 0, 0, 0, 0});
       }},
      {"camera.position[2]", [](json& j) { j["camera"]["position"][2] = nullptr; }},
      {"camera.look_at",
       [](json& j) {
         j["camera"]["look_at"] = json::array({0, 1, 3});
       }},
      {"camera.up",
       [](json& j) {
         j["camera"]["up"] = json::array({0, 0, 1});
       }},
      {"camera.rotation",
       [](json& j) {
         j["camera"]["rotation"] =
             json::array({json::array({1, 0, 0}), json::array({0, 1, 0}), json::array({0, 0, 1})});
       }},
      {"camera.exposure", [](json& j) { j["camera"]["exposure"] = -1; }},
      {"camera.gain", [](json& j) { j["camera"]["gain"] = 1; }},
      {"detector.family", [](json& j) { j["detector"]["family"] = "tag99h9"; }},
      {"detector.quad_decimate", [](json& j) { j["detector"]["quad_decimate"] = 0.5; }},
      {"detector.max_hamming", [](json& j) { j["detector"]["max_hamming"] = 3; }},
      {"marker_size", [](json& j) { j["marker_size"] = 0; }},
      {"markers", [](json& j) { j["markers"] = json::array(); }},
      {"markers[0].id", [](json& j) { j["markers"][0]["id"] = 587; }},
      {"markers[0].light", [](json& j) { j["markers"][0].erase("light"); }},
      {"markers[0].light_direction",
       [](json& j) {
         j["markers"][0]["light_direction"] = json::array({0, 0, 0});
       }},
      {"markers[0].light_offset[1]", [](json& j) { j["markers"][0]["light_offset"][1] = "up"; }},
      {"markers[0].brightness.radius",
       [](json& j) { j["markers"][0]["brightness"]["radius"] = -0.1; }},
      {"markers[0].size", [](json& j) { j["markers"][0]["size"] = -1; }},
      {"markers[0].colour", [](json& j) { j["markers"][0]["colour"] = 1; }},
      {"markers[1].id",
       [](json& j) {
         j["markers"].push_back(j["markers"][0]);
         j["markers"][1]["light"] = "other";
       }},
      {"markers[1].light",
       [](json& j) {
         j["markers"].push_back(j["markers"][0]);
         j["markers"][1]["id"] = 4;
       }},
      {"thresholds.confirm_frames", [](json& j) { j["thresholds"]["confirm_frames"] = 0; }},
      {"thresholds.off_fraction", [](json& j) { j["thresholds"]["off_fraction"] = 1.5; }},
      {"thresholds.positon", [](json& j) { j["thresholds"]["positon"] = 0.1; }},
      {"pose.ambiguity_ratio", [](json& j) { j["pose"]["ambiguity_ratio"] = 0.5; }},
  };
  for (const auto& c : cases) {
    json j = valid();
    c.edit(j);
    try {
      parse_tracking_config(j);
      ADD_FAILURE() << c.field << ": accepted";
    } catch (const TrackingConfigError& e) {
      EXPECT_EQ(e.field(), c.field) << e.what();
    }
  }
}

TEST(TrackingConfig, FileErrorsNameTheFileAndField) {
  const auto dir = std::filesystem::path(testing::TempDir());
  const auto path = dir / "bad_tracking.json";
  json j = valid();
  j["camera"]["fy"] = -2;
  std::ofstream(path) << j.dump();
  try {
    load_tracking_config(path);
    FAIL();
  } catch (const TrackingConfigError& e) {
    EXPECT_EQ(e.field(), "camera.fy");
    EXPECT_NE(std::string(e.what()).find("bad_tracking.json"), std::string::npos);
  }
  std::ofstream(path) << "{ nope";
  EXPECT_THROW(load_tracking_config(path), TrackingConfigError);
}

}  // namespace
}  // namespace tilf::tracking
