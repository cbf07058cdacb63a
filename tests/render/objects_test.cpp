// Objects JSON (docs/rendering.md): the scene loader's parsing reused, every error naming its
// field, and the checks against a room (capture region, catcher names).
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include "test_support.hpp"

#include <tilf/render/objects.hpp>

namespace tilf {
namespace {

using test::apply_edits;
using test::kInf;
using test::kNaN;
using test::kScenes;

using nlohmann::json;

json base_objects() {
  return json::parse(R"({
    "name": "test objects",
    "materials": {
      "white":  {"type": "lambertian", "albedo": 0.8},
      "chrome": {"type": "mirror"}
    },
    "objects": [
      {"name": "ball", "material": "white", "sphere": {"center": [0, 1, 0], "radius": 0.25}},
      {"name": "cube", "material": "chrome", "box": {"min": [0.5, 0.6, 0.5], "max": [0.8, 0.9, 0.8]},
       "transform": {"translate": [0.1, 0, 0]}}
    ],
    "catcher": ["floor"],
    "cameras": {"near": {"type": "perspective", "position": [0, 1, 2], "look_at": [0, 1, 0]}}
  })");
}

TEST(Objects, ParsesShapesMaterialsCatcherAndCameras) {
  const ObjectSet set = parse_objects(base_objects(), ".");
  EXPECT_EQ(set.scene.name, "test objects");
  ASSERT_EQ(set.scene.surfaces.size(), 2u);
  EXPECT_TRUE(set.scene.surfaces[0].is_sphere);
  EXPECT_EQ(set.scene.material_names[set.scene.surfaces[1].material], "chrome");
  EXPECT_FLOAT_EQ(set.scene.bounds().hi.x, 0.9f);  // the transform applied
  EXPECT_EQ(set.catcher, std::vector<std::string>{"floor"});
  EXPECT_EQ(set.scene.cameras.count("near"), 1u);
  EXPECT_TRUE(set.scene.lights.empty());
}

struct BadObjects {
  std::vector<std::pair<std::string, json>> edits;  // JSON pointer → value (discarded: erase)
  std::string field;
  std::string message;
};

class RejectedObjects : public testing::TestWithParam<BadObjects> {};

TEST_P(RejectedObjects, NamesTheField) {
  const BadObjects& c = GetParam();
  json j = base_objects();
  apply_edits(j, c.edits);
  try {
    parse_objects(j, testing::TempDir());
    FAIL() << "accepted: " << j.dump();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), c.field) << e.what();
    EXPECT_NE(e.message().find(c.message), std::string::npos) << e.what();
  }
}

const json kDiscard = json(json::value_t::discarded);

INSTANTIATE_TEST_SUITE_P(
    Objects, RejectedObjects,
    testing::Values(
        BadObjects{{{"/objects", kDiscard}}, "objects", "required"},
        BadObjects{{{"/objects", json::array()}}, "objects", "at least one"},
        BadObjects{{{"/objects", json::object()}}, "objects", "must be an array"},
        BadObjects{{{"/surfaces", json::array()}}, "surfaces", "unknown key"},
        BadObjects{{{"/objects/0/sphere/raduis", 0.2}}, "objects[0].sphere.raduis", "radius"},
        BadObjects{{{"/objects/0/sphere/radius", 0.0}}, "objects[0].sphere.radius", "> 0"},
        BadObjects{{{"/objects/0/sphere/radius", kNaN}}, "objects[0].sphere.radius", "finite"},
        BadObjects{{{"/objects/0/sphere/center/1", kInf}}, "objects[0].sphere.center[1]", "finite"},
        BadObjects{{{"/objects/0/sphere/center/1", 1e39}}, "objects[0].sphere.center[1]", "range"},
        BadObjects{{{"/objects/1/material", "gold"}}, "objects[1].material", "unknown material"},
        BadObjects{{{"/objects/1/name", "ball"}}, "objects[1].name", "duplicate"},
        BadObjects{{{"/objects/1/transform/scale", -1.0}}, "objects[1].transform.scale", "> 0"},
        BadObjects{{{"/objects/0/obj", "missing.obj"}}, "objects[0]", "exactly one shape"},
        BadObjects{{{"/materials/white/albedo", 1.5}}, "materials.white.albedo", "[0, 1)"},
        BadObjects{{{"/catcher", "floor"}}, "catcher", "array"},
        BadObjects{{{"/catcher/1", 3}}, "catcher[1]", "string"},
        BadObjects{{{"/catcher/0", ""}}, "catcher[0]", "empty"},
        BadObjects{{{"/cameras/near/fov_deg", 0.0}}, "cameras.near.fov_deg", "(0, 180)"},
        BadObjects{{{"/lights", json::array()}}, "lights", "unknown key"}));

Scene room_with_floor() {
  Scene room;
  room.name = "room";
  room.materials.push_back(make_lambertian(Rgb(0.5f)));
  room.material_names.push_back("grey");
  Surface floor;
  floor.name = "floor";
  floor.mesh = make_quad(4.0f, 4.0f);
  room.surfaces.push_back(floor);
  return room;
}

TEST(Objects, ObjectsOutsideTheRegionAreRejectedByName) {
  const ObjectSet set = parse_objects(base_objects(), ".");
  EXPECT_NO_THROW(check_objects_inside(set, Bounds3{Vec3(-1, 0.5, -1), Vec3(1, 1.5, 1)}));
  try {
    // The cube reaches x = 0.9: outside a region ending at 0.85.
    check_objects_inside(set, Bounds3{Vec3(-1, 0.5, -1), Vec3(0.85f, 1.5, 1)});
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects[1]");
    EXPECT_NE(e.message().find("'cube'"), std::string::npos) << e.what();
  }
  try {
    check_objects_inside(set, Bounds3{Vec3(-1, 0.8, -1), Vec3(1, 1.5, 1)});  // the ball's bottom
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects[0]");
    EXPECT_NE(e.message().find("'ball'"), std::string::npos) << e.what();
  }
}

TEST(Objects, CatcherNamesMustBeRoomSurfaces) {
  ObjectSet set = parse_objects(base_objects(), ".");
  const Scene room = room_with_floor();
  EXPECT_EQ(catcher_surfaces(set, room), std::vector<int>{0});
  set.catcher.push_back("table");
  try {
    catcher_surfaces(set, room);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "catcher[1]");
    EXPECT_NE(e.message().find("'table'"), std::string::npos) << e.what();
  }
}

TEST(Objects, WithObjectsAppendsSurfacesMaterialsAndCameras) {
  const ObjectSet set = parse_objects(base_objects(), ".");
  const Scene merged = with_objects(room_with_floor(), set);
  ASSERT_EQ(merged.surfaces.size(), 3u);
  EXPECT_EQ(merged.materials.size(), 3u);
  EXPECT_EQ(merged.material_names[merged.surfaces[2].material], "chrome");
  EXPECT_EQ(merged.cameras.count("near"), 1u);
}

TEST(Objects, FileErrorsNameFileAndField) {
  const std::filesystem::path path = std::filesystem::path(testing::TempDir()) / "objects.json";
  std::ofstream(path) << R"({"materials": {}, "objects": [{"name": "x", "material": "none",)"
                      << R"( "sphere": {"center": [0, 0, 0], "radius": 1}}]})";
  try {
    load_objects(path);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects[0].material");
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  std::ofstream(path) << R"({"objects": [], "objects": []})";
  try {
    load_objects(path);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects");
    EXPECT_NE(e.message().find("duplicate"), std::string::npos) << e.what();
  }
}

TEST(Objects, CameraFilesParseAndNameTheirFields) {
  const std::filesystem::path path = std::filesystem::path(testing::TempDir()) / "camera.json";
  std::ofstream(path) << R"({"type": "perspective", "position": [0, 1, 3], "look_at": [0, 1, 0]})";
  const Camera c = load_camera(path);
  EXPECT_FLOAT_EQ(c.position.z, 3.0f);
  try {
    parse_camera(
        json::parse(R"({"type": "perspective", "position": [0, 1, 3], "look_at": [0, 1, 3]})"));
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "look_at");
  }
}

TEST(Objects, BundledObjectsLieInsideTheirRoomsAndCatchOnRoomSurfaces) {
  for (const char* room_name : {"simple-room", "studio"}) {
    const Scene room = load_scene(kScenes / room_name / "scene.json");
    const ObjectSet set = load_objects(kScenes / room_name / "objects.json");
    EXPECT_EQ(set.scene.surfaces.size(), 3u) << room_name;
    EXPECT_NO_THROW(check_objects_inside(set, room.capture_region)) << room_name;
    EXPECT_EQ(catcher_surfaces(set, room).size(), 1u) << room_name;
  }
}

}  // namespace
}  // namespace tilf
