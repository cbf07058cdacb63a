#include <cctype>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include "test_support.hpp"

#include <tilf/render/image_io.hpp>
#include <tilf/render/scene_loader.hpp>

namespace tilf {
namespace {

using test::apply_edits;
using test::expect_vec;
using test::face_normal;
using test::kInf;
using test::kNaN;
using test::kScenes;
using test::read_file;
using test::temp_path;
using test::write_file;

using nlohmann::json;

// Reference FNV-1a 64, independent of the loader's.
std::string fnv1a64_hex(const std::string& bytes) {
  std::uint64_t h = 0xcbf29ce484222325ull;
  for (const unsigned char c : bytes)
    h = (h ^ c) * 0x100000001b3ull;
  char buf[17];
  std::snprintf(buf, sizeof(buf), "%016llx", static_cast<unsigned long long>(h));
  return buf;
}

const Surface& surface(const Scene& scene, const std::string& name) {
  for (const auto& s : scene.surfaces) {
    if (s.name == name) return s;
  }
  throw std::runtime_error("no surface " + name);
}

const std::string& material_of(const Scene& scene, const std::string& surface_name) {
  return scene.material_names.at(static_cast<std::size_t>(surface(scene, surface_name).material));
}

Bounds3 mesh_bounds(const TriangleMesh& m) {
  Bounds3 b;
  for (const auto& p : m.positions)
    b.extend(p);
  return b;
}

// Every triangle of the surface faces towards (sign > 0) or away from (sign < 0) point c.
void expect_faces(const Surface& s, const Vec3& c, float sign) {
  ASSERT_FALSE(s.is_sphere);
  for (const auto& t : s.mesh.indices) {
    const Vec3 mid = (s.mesh.positions[t.x] + s.mesh.positions[t.y] + s.mesh.positions[t.z]) / 3.0f;
    EXPECT_GT(sign * glm::dot(face_normal(s.mesh, t), c - mid), 0.0f) << s.name;
  }
}

bool overlaps(const Bounds3& a, const Bounds3& b) {
  return a.lo.x < b.hi.x && b.lo.x < a.hi.x && a.lo.y < b.hi.y && b.lo.y < a.hi.y &&
         a.lo.z < b.hi.z && b.lo.z < a.hi.z;
}

// ---------------------------------------------------------------- bundled scenes

void expect_room_14x6x14(const Scene& scene) {
  expect_vec(scene.bounds().lo, Vec3(-7, 0, -7));
  expect_vec(scene.bounds().hi, Vec3(7, 6, 7));
  expect_vec(scene.capture_region.lo, Vec3(-5, 0.5f, -5));
  expect_vec(scene.capture_region.hi, Vec3(5, 2, 5));
  ASSERT_EQ(scene.lights.size(), 1u);
  const Light* spot = scene.find_light("spot");
  ASSERT_NE(spot, nullptr);
  EXPECT_EQ(spot->type, LightType::Spot);
  expect_vec(spot->position, Vec3(0, 5.5f, 0));
  expect_vec(spot->direction, Vec3(0, -1, 0));
  EXPECT_NEAR(spot->cone_angle, 30.0f * kPi / 180.0f, 1e-6f);
  EXPECT_FLOAT_EQ(spot->radius, 0.1f);
  EXPECT_GT(spot->emission.r, 0.0f);
  EXPECT_TRUE(spot->on);
  // Walls: −X red, +X green, −Z blue, +Z yellow, each a quad facing the room.
  const Vec3 inside(0, 3, 0);
  for (const auto& [name, colour] :
       std::vector<std::pair<std::string, Rgb>>{{"wall-x-", Rgb(1, 0, 0)},
                                                {"wall-x+", Rgb(0, 1, 0)},
                                                {"wall-z-", Rgb(0, 0, 1)},
                                                {"wall-z+", Rgb(1, 1, 0)},
                                                {"floor", Rgb(1, 1, 1)},
                                                {"ceiling", Rgb(1, 1, 1)}}) {
    SCOPED_TRACE(name);
    const Surface& s = surface(scene, name);
    EXPECT_EQ(s.mesh.triangle_count(), 2u);
    expect_faces(s, inside, 1.0f);
    const Rgb albedo =
        scene.materials.at(static_cast<std::size_t>(s.material))->diffuse_albedo(Vec2(0.5f));
    for (int c = 0; c < 3; ++c) {
      if (colour[c] > 0.0f) {
        EXPECT_GE(albedo[c], 0.45f);
      } else {
        EXPECT_LT(albedo[c], 0.15f);
      }
    }
  }
  const Rgb floor = scene.materials.at(surface(scene, "floor").material)->diffuse_albedo(Vec2(0));
  const Rgb ceiling =
      scene.materials.at(surface(scene, "ceiling").material)->diffuse_albedo(Vec2(0));
  expect_vec(floor, Rgb(0.5f));
  expect_vec(ceiling, Rgb(0.8f));
  EXPECT_EQ(mesh_bounds(surface(scene, "floor").mesh).hi.y, 0.0f);
  EXPECT_EQ(mesh_bounds(surface(scene, "wall-x-").mesh).lo.x, -7.0f);
}

void expect_cameras(const Scene& scene) {
  for (const char* name : {"main", "top", "tracker"}) {
    ASSERT_TRUE(scene.cameras.count(name)) << name;
    EXPECT_EQ(scene.cameras.at(name).type, CameraType::Perspective) << name;
    EXPECT_TRUE(scene.bounds().contains(scene.cameras.at(name).position)) << name;
  }
  ASSERT_TRUE(scene.cameras.count("probe"));
  const Camera& probe = scene.cameras.at("probe");
  EXPECT_EQ(probe.type, CameraType::Equirect);
  expect_vec(probe.position, 0.5f * (scene.capture_region.lo + scene.capture_region.hi));
}

TEST(BundledScenes, SimpleRoom) {
  const Scene scene = load_scene(kScenes / "simple-room/scene.json");
  EXPECT_EQ(scene.name, "simple-room");
  EXPECT_EQ(scene.surfaces.size(), 6u);
  EXPECT_EQ(scene.triangle_count(), 12u);
  expect_room_14x6x14(scene);
  expect_cameras(scene);
  // The tracker looks at the light.
  const Camera& tracker = scene.cameras.at("tracker");
  const Vec3 to_light = glm::normalize(scene.find_light("spot")->position - tracker.position);
  EXPECT_GT(glm::dot(-tracker.orientation[2], to_light), 0.99f);
  EXPECT_EQ(scene.source_hash, fnv1a64_hex(read_file(kScenes / "simple-room/scene.json")));
}

TEST(BundledScenes, UnevenRoom) {
  const Scene scene = load_scene(kScenes / "uneven-room/scene.json");
  EXPECT_EQ(scene.name, "uneven-room");
  EXPECT_EQ(scene.surfaces.size(), 9u);
  EXPECT_EQ(scene.triangle_count(), 12u + 3u * 12u);
  expect_room_14x6x14(scene);
  expect_cameras(scene);
  for (const char* name : {"pillar1", "pillar2", "ridge"}) {
    SCOPED_TRACE(name);
    const Surface& s = surface(scene, name);
    const Bounds3 b = mesh_bounds(s.mesh);
    expect_faces(s, 0.5f * (b.lo + b.hi), -1.0f);  // outward
    EXPECT_FALSE(overlaps(b, scene.capture_region));
  }
  // The ridge is long and low, along a wall.
  const Vec3 ridge = mesh_bounds(surface(scene, "ridge").mesh).extent();
  EXPECT_GT(std::max(ridge.x, ridge.z), 8.0f);
  EXPECT_LT(ridge.y, 2.0f);
}

TEST(BundledScenes, Studio) {
  const Scene scene = load_scene(kScenes / "studio/scene.json");
  EXPECT_EQ(scene.name, "studio");
  const Vec3 room = scene.bounds().extent();
  expect_vec(room, Vec3(6, 3, 5));
  EXPECT_EQ(scene.triangle_count(), 6u * 2u + 3u * 12u);
  ASSERT_EQ(scene.lights.size(), 3u);
  for (const char* id : {"panel1", "panel2"}) {
    SCOPED_TRACE(id);
    const Light* panel = scene.find_light(id);
    ASSERT_NE(panel, nullptr);
    EXPECT_EQ(panel->type, LightType::Rect);
    expect_vec(panel->direction, Vec3(0, -1, 0));
    EXPECT_FALSE(panel->two_sided);
    EXPECT_NEAR(glm::dot(panel->tangent, panel->direction), 0.0f, 1e-6f);
    EXPECT_GT(panel->position.y, 2.9f);  // on the ceiling
    EXPECT_GT(panel->width * panel->height, 0.0f);
  }
  const Light* spot = scene.find_light("spot");
  ASSERT_NE(spot, nullptr);
  EXPECT_EQ(spot->type, LightType::Spot);
  EXPECT_NEAR(glm::length(spot->direction), 1.0f, 1e-6f);
  expect_cameras(scene);

  // Two red screens and a table whose top carries the capture region.
  for (const char* name : {"screen1", "screen2"}) {
    const Rgb a = scene.materials.at(surface(scene, name).material)->diffuse_albedo(Vec2(0.5f));
    EXPECT_GT(a.r, 0.4f);
    EXPECT_LT(a.g, 0.15f);
    EXPECT_LT(a.b, 0.15f);
  }
  EXPECT_EQ(material_of(scene, "screen1"), material_of(scene, "screen2"));
  const Bounds3 table = mesh_bounds(surface(scene, "table").mesh);
  const Bounds3& region = scene.capture_region;
  expect_vec(region.extent(), Vec3(1.2f, 0.5f, 0.8f));
  EXPECT_GE(region.lo.y, table.hi.y);
  EXPECT_LT(region.lo.y - table.hi.y, 0.05f);
  EXPECT_GE(region.lo.x, table.lo.x);
  EXPECT_LE(region.hi.x, table.hi.x);
  EXPECT_GE(region.lo.z, table.lo.z);
  EXPECT_LE(region.hi.z, table.hi.z);
}

// ---------------------------------------------------------------- parsing

// A small valid scene touching every feature; the error cases below each break one thing.
json base_scene() {
  return json::parse(R"({
    "name": "base",
    "materials": {
      "wall":  {"type": "lambertian", "albedo": [0.5, 0.4, 0.3]},
      "metal": {"type": "conductor", "f0": [0.9, 0.6, 0.3], "roughness": 0.2},
      "shiny": {"type": "plastic", "diffuse": 0.4, "roughness": 0.1, "ior": 1.4},
      "glass": {"type": "mirror"}
    },
    "surfaces": [
      {"name": "room", "material": "wall", "box": {"min": [-5, 0, -5], "max": [5, 4, 5], "inward": true}},
      {"name": "mat", "material": "shiny", "quad": {"center": [0, 0.01, 0], "size": [2, 1]}},
      {"name": "ball", "material": "metal", "sphere": {"center": [3, 1, 3], "radius": 0.5}}
    ],
    "lights": [
      {"id": "bulb", "type": "point", "position": [0, 3.5, 0], "intensity": 10, "radius": 0.05},
      {"id": "spot", "type": "spot", "position": [2, 3.5, 0], "direction": [0, -2, 0],
       "intensity": [10, 9, 8], "radius": 0.1, "cone_angle_deg": 40, "falloff": 0.25},
      {"id": "panel", "type": "rect", "position": [-2, 3.9, 0], "direction": [0, -1, 0],
       "tangent": [1, 0, 0], "width": 1, "height": 0.5, "radiance": [5, 5, 5]}
    ],
    "cameras": {
      "main": {"type": "perspective", "position": [0, 1.5, 4.5], "look_at": [0, 1, 0], "fov_deg": 50},
      "probe": {"type": "equirect", "position": [0, 1, 0]}
    },
    "capture_region": {"min": [-1, 0.5, -1], "max": [1, 2, 1]}
  })");
}

TEST(SceneLoader, BaseSceneParses) {
  const Scene scene = parse_scene(base_scene(), testing::TempDir());
  EXPECT_EQ(scene.name, "base");
  EXPECT_EQ(scene.materials.size(), 4u);
  ASSERT_EQ(scene.material_names.size(), 4u);
  EXPECT_EQ(scene.surfaces.size(), 3u);
  EXPECT_EQ(scene.triangle_count(), 12u + 2u);
  EXPECT_EQ(material_of(scene, "ball"), "metal");
  const Surface& ball = surface(scene, "ball");
  EXPECT_TRUE(ball.is_sphere);
  expect_vec(ball.sphere.center, Vec3(3, 1, 3));
  EXPECT_FLOAT_EQ(ball.sphere.radius, 0.5f);
  expect_vec(mesh_bounds(surface(scene, "mat").mesh).lo, Vec3(-1, 0.01f, -0.5f));

  const Light* spot = scene.find_light("spot");
  ASSERT_NE(spot, nullptr);
  expect_vec(spot->direction, Vec3(0, -1, 0));  // normalised
  expect_vec(spot->emission, Rgb(10, 9, 8));
  EXPECT_NEAR(spot->cone_angle, 40.0f * kPi / 180.0f, 1e-6f);  // full angle, radians
  EXPECT_FLOAT_EQ(spot->falloff, 0.25f);
  const Light* bulb = scene.find_light("bulb");
  ASSERT_NE(bulb, nullptr);
  EXPECT_EQ(bulb->type, LightType::Point);
  expect_vec(bulb->emission, Rgb(10));
  const Light* panel = scene.find_light("panel");
  ASSERT_NE(panel, nullptr);
  EXPECT_EQ(panel->type, LightType::Rect);
  EXPECT_FLOAT_EQ(panel->width, 1.0f);
  EXPECT_FLOAT_EQ(panel->height, 0.5f);
  EXPECT_EQ(scene.find_light("none"), nullptr);
  EXPECT_EQ(scene.cameras.size(), 2u);
  EXPECT_EQ(scene.source_hash.size(), 16u);
  EXPECT_EQ(scene.source_hash, fnv1a64_hex(base_scene().dump()));
}

TEST(SceneLoader, ReferenceHashMatchesKnownVectors) {
  // Guards the test's own FNV-1a against the published test vectors.
  EXPECT_EQ(fnv1a64_hex(""), "cbf29ce484222325");
  EXPECT_EQ(fnv1a64_hex("a"), "af63dc4c8601ec8c");
  EXPECT_EQ(fnv1a64_hex("foobar"), "85944171f73967e8");
}

TEST(SceneLoader, FindLightReturnsMutableLight) {
  Scene scene = parse_scene(base_scene(), testing::TempDir());
  Light* bulb = scene.find_light("bulb");
  ASSERT_NE(bulb, nullptr);
  bulb->intensity = 0.25f;
  EXPECT_FLOAT_EQ(std::as_const(scene).find_light("bulb")->intensity, 0.25f);
}

TEST(SceneLoader, QuadNormalAndTangentPlaceWalls) {
  json j = base_scene();
  // A wall facing +X: width runs horizontally (z), depth vertically (y).
  j["surfaces"][1]["quad"] = {{"center", {-4.9, 2, 0}}, {"size", {6, 3}}, {"normal", {2, 0, 0}}};
  const Scene scene = parse_scene(j, testing::TempDir());
  const Surface& wall = surface(scene, "mat");
  const Bounds3 b = mesh_bounds(wall.mesh);
  expect_vec(b.lo, Vec3(-4.9f, 0.5f, -3));
  expect_vec(b.hi, Vec3(-4.9f, 3.5f, 3));
  for (const auto& t : wall.mesh.indices)
    expect_vec(face_normal(wall.mesh, t), Vec3(1, 0, 0));
  for (const auto& n : wall.mesh.normals)
    expect_vec(n, Vec3(1, 0, 0));

  // An explicit tangent turns the width edge vertical.
  j["surfaces"][1]["quad"]["tangent"] = {0, 1, 0};
  const Bounds3 b2 = mesh_bounds(surface(parse_scene(j, testing::TempDir()), "mat").mesh);
  expect_vec(b2.lo, Vec3(-4.9f, -1, -1.5f));
  expect_vec(b2.hi, Vec3(-4.9f, 5, 1.5f));
}

TEST(SceneLoader, TransformIsTranslateRotateScale) {
  json j = base_scene();
  j["surfaces"].push_back(
      {{"name", "crate"},
       {"material", "wall"},
       {"box", {{"min", {0, 0, 0}}, {"max", {2, 1, 1}}}},
       {"transform", {{"translate", {3, 0, -2}}, {"rotate_deg", {0, 90, 0}}, {"scale", 0.5}}}});
  j["surfaces"].push_back({{"name", "orb"},
                           {"material", "glass"},
                           {"sphere", {{"center", {1, 0, 0}}, {"radius", 0.2}}},
                           {"transform", {{"translate", {0, 2, 0}}, {"scale", {2, 2, 2}}}}});
  const Scene scene = parse_scene(j, testing::TempDir());
  // Scale 0.5: [0,1]×[0,0.5]×[0,0.5]; +90° about Y: (x, z) → (z, −x); then translate.
  const Bounds3 crate = mesh_bounds(surface(scene, "crate").mesh);
  expect_vec(crate.lo, Vec3(3, 0, -3));
  expect_vec(crate.hi, Vec3(3.5f, 0.5f, -2));
  const Surface& orb = surface(scene, "orb");
  expect_vec(orb.sphere.center, Vec3(2, 2, 0));
  EXPECT_FLOAT_EQ(orb.sphere.radius, 0.4f);

  // Axis-angle form: 90° about +Z takes (x, y) to (−y, x).
  j["surfaces"][3]["transform"] = {{"translate", {-3, 0, 3}},
                                   {"rotate_deg", {{"axis", {0, 0, 3}}, {"angle", 90}}}};
  const Bounds3 turned = mesh_bounds(surface(parse_scene(j, testing::TempDir()), "crate").mesh);
  expect_vec(turned.lo, Vec3(-4, 0, 3));
  expect_vec(turned.hi, Vec3(-3, 2, 4));
}

TEST(SceneLoader, DefaultsApplyWhenKeysAreOmitted) {
  json j = base_scene();
  j["lights"][1].erase("falloff");
  j["lights"][1].erase("cone_angle_deg");
  j["lights"][0].erase("radius");
  j["lights"][0]["color"] = {1, 0.5, 0.25};
  j["lights"][0]["on"] = false;
  j.erase("cameras");
  j.erase("capture_region");
  const Scene scene = parse_scene(j, testing::TempDir());
  const Light defaults;
  EXPECT_FLOAT_EQ(scene.find_light("spot")->falloff, defaults.falloff);
  EXPECT_FLOAT_EQ(scene.find_light("spot")->cone_angle, defaults.cone_angle);
  EXPECT_FLOAT_EQ(scene.find_light("bulb")->radius, defaults.radius);
  expect_vec(scene.find_light("bulb")->color, Rgb(1, 0.5f, 0.25f));
  EXPECT_FALSE(scene.find_light("bulb")->on);
  EXPECT_TRUE(scene.cameras.empty());
  EXPECT_TRUE(scene.capture_region.empty());
}

// ---------------------------------------------------------------- rejected scenes

// Each case edits the valid base scene at JSON pointers; kErase removes the key instead.
const json kErase(json::value_t::discarded);
using Edits = std::vector<std::pair<std::string, json>>;

struct BadScene {
  const char* what;
  Edits edits;
  std::string field;
  std::string message;  // a substring of SceneError::message()
};

class RejectedScene : public testing::TestWithParam<BadScene> {};

TEST_P(RejectedScene, NamesTheField) {
  const BadScene& c = GetParam();
  // Files some cases refer to, relative to the base directory.
  write_file(temp_path("texture.txt"), "not an image");
  write_file(temp_path("corrupt.png"), "not a png");
  write_file(temp_path("faceless.obj"), "v 0 0 0\n");
  json j = base_scene();
  apply_edits(j, c.edits);
  try {
    parse_scene(j, testing::TempDir());
    FAIL() << "accepted: " << j.dump();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), c.field) << e.what();
    EXPECT_NE(e.message().find(c.message), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()), c.field.empty() ? e.message() : c.field + ": " + e.message());
  }
}

const json kStatue = {{"name", "statue"}, {"material", "wall"}, {"obj", "missing.obj"}};
const json kFaceless = {{"name", "statue"}, {"material", "wall"}, {"obj", "faceless.obj"}};

const BadScene kBadScenes[] = {
    // lights: emitter sizes
    {"zero radius", {{"/lights/1/radius", 0}}, "lights[1].radius", "must be > 0 (got 0)"},
    {"negative radius", {{"/lights/0/radius", -1}}, "lights[0].radius", "> 0"},
    {"zero width", {{"/lights/2/width", 0}}, "lights[2].width", "> 0"},
    {"negative height", {{"/lights/2/height", -0.5}}, "lights[2].height", "> 0"},
    {"rect without width", {{"/lights/2/width", kErase}}, "lights[2].width", "required"},
    // lights: emission
    {"negative intensity", {{"/lights/0/intensity", -1}}, "lights[0].intensity", ">= 0"},
    {"negative channel", {{"/lights/1/intensity", {1, -1, 1}}}, "lights[1].intensity[1]", ">= 0"},
    {"NaN radiance", {{"/lights/2/radiance", kNaN}}, "lights[2].radiance", "finite"},
    {"infinite channel", {{"/lights/2/radiance", {1, 1, kInf}}}, "lights[2].radiance[2]", "finite"},
    {"missing intensity", {{"/lights/0/intensity", kErase}}, "lights[0].intensity", "required"},
    {"radiance on a point", {{"/lights/0/radiance", 1}}, "lights[0].radiance", "unknown key"},
    {"intensity on a rect", {{"/lights/2/intensity", 1}}, "lights[2].intensity", "unknown key"},
    {"negative colour", {{"/lights/0/color", {-1, 1, 1}}}, "lights[0].color[0]", ">= 0"},
    // lights: geometry
    {"infinite position", {{"/lights/0/position/2", kInf}}, "lights[0].position[2]", "finite"},
    {"beyond float range", {{"/lights/0/position/0", 1e39}}, "lights[0].position[0]", "range"},
    {"position of two", {{"/lights/0/position", {1, 2}}}, "lights[0].position", "3 numbers"},
    {"position as string", {{"/lights/0/position", "up"}}, "lights[0].position", "3 numbers"},
    {"element as string", {{"/lights/0/position/1", "3"}}, "lights[0].position[1]", "number"},
    {"missing position", {{"/lights/0/position", kErase}}, "lights[0].position", "required"},
    {"zero spot direction",
     {{"/lights/1/direction", {0, 0, 0}}},
     "lights[1].direction",
     "zero length"},
    {"zero rect direction",
     {{"/lights/2/direction", {0, 0, 0}}},
     "lights[2].direction",
     "zero length"},
    {"spot without direction",
     {{"/lights/1/direction", kErase}},
     "lights[1].direction",
     "required"},
    {"tangent along normal",
     {{"/lights/2/tangent", {1, -1, 0}}},
     "lights[2].tangent",
     "perpendicular"},
    {"zero cone", {{"/lights/1/cone_angle_deg", 0}}, "lights[1].cone_angle_deg", "(0, 180]"},
    {"cone beyond 180",
     {{"/lights/1/cone_angle_deg", 200}},
     "lights[1].cone_angle_deg",
     "(0, 180]"},
    {"falloff above 1", {{"/lights/1/falloff", 1.5}}, "lights[1].falloff", "[0, 1]"},
    {"two_sided not bool", {{"/lights/2/two_sided", 1}}, "lights[2].two_sided", "true or false"},
    // lights: identity and keys
    {"duplicate id", {{"/lights/2/id", "bulb"}}, "lights[2].id", "duplicate light id 'bulb'"},
    {"empty id", {{"/lights/1/id", ""}}, "lights[1].id", "empty"},
    {"unknown type", {{"/lights/0/type", "laser"}}, "lights[0].type", "unknown light type"},
    {"typo in key", {{"/lights/0/raduis", 0.1}}, "lights[0].raduis", "did you mean 'radius'"},
    {"lights not a list", {{"/lights", json::object()}}, "lights", "array"},
    {"light not an object", {{"/lights/1", 3}}, "lights[1]", "object"},
    // materials
    {"albedo of 1", {{"/materials/wall/albedo/2", 1.0}}, "materials.wall.albedo[2]", "[0, 1)"},
    {"albedo above 1", {{"/materials/wall/albedo", 1.5}}, "materials.wall.albedo", "[0, 1)"},
    {"negative albedo", {{"/materials/wall/albedo/0", -0.1}}, "materials.wall.albedo[0]", "[0, 1)"},
    {"NaN albedo", {{"/materials/wall/albedo/1", kNaN}}, "materials.wall.albedo[1]", "finite"},
    {"missing albedo", {{"/materials/wall/albedo", kErase}}, "materials.wall.albedo", "required"},
    {"unknown material type",
     {{"/materials/wall/type", "velvet"}},
     "materials.wall.type",
     "velvet"},
    {"unknown material key",
     {{"/materials/wall/color", 0.5}},
     "materials.wall.color",
     "unknown key"},
    {"zero roughness", {{"/materials/metal/roughness", 0}}, "materials.metal.roughness", "(0, 1]"},
    {"f0 above 1", {{"/materials/metal/f0", {1.1, 0.5, 0.5}}}, "materials.metal.f0[0]", "[0, 1]"},
    {"ior of 1", {{"/materials/shiny/ior", 1.0}}, "materials.shiny.ior", "> 1"},
    {"plastic diffuse of 1",
     {{"/materials/shiny/diffuse", 1}},
     "materials.shiny.diffuse",
     "[0, 1)"},
    {"mirror above 1",
     {{"/materials/glass/reflectance", {1.2, 1, 1}}},
     "materials.glass.reflectance[0]",
     "[0, 1]"},
    {"negative emission", {{"/materials/wall/emission", -1}}, "materials.wall.emission", ">= 0"},
    {"missing texture",
     {{"/materials/wall/albedo", kErase}, {"/materials/wall/texture", "no.png"}},
     "materials.wall.texture",
     "file not found"},
    {"texture of unknown format",
     {{"/materials/wall/albedo", kErase}, {"/materials/wall/texture", "texture.txt"}},
     "materials.wall.texture",
     "unsupported texture format"},
    {"corrupt PNG texture",
     {{"/materials/wall/albedo", kErase}, {"/materials/wall/texture", "corrupt.png"}},
     "materials.wall.texture",
     "cannot read texture"},
    {"tint without texture", {{"/materials/wall/tint", 0.5}}, "materials.wall.tint", "unknown key"},
    {"materials not an object", {{"/materials", json::array()}}, "materials", "object"},
    // surfaces
    {"unknown material name",
     {{"/surfaces/1/material", "nope"}},
     "surfaces[1].material",
     "unknown material 'nope'"},
    {"two shapes", {{"/surfaces/0/quad", {{"size", {1, 1}}}}}, "surfaces[0]", "exactly one shape"},
    {"no shape", {{"/surfaces/0/box", kErase}}, "surfaces[0]", "needs a shape"},
    {"missing OBJ", {{"/surfaces/-", kStatue}}, "surfaces[3].obj", "file not found"},
    {"OBJ without faces", {{"/surfaces/-", kFaceless}}, "surfaces[3].obj", "faceless.obj"},
    {"zero sphere radius", {{"/surfaces/2/sphere/radius", 0}}, "surfaces[2].sphere.radius", "> 0"},
    {"box max below min", {{"/surfaces/0/box/max/1", -1}}, "surfaces[0].box.max[1]", "> min[1]"},
    {"inward not bool",
     {{"/surfaces/0/box/inward", "yes"}},
     "surfaces[0].box.inward",
     "true or false"},
    {"zero quad width", {{"/surfaces/1/quad/size/0", 0}}, "surfaces[1].quad.size[0]", "> 0"},
    {"quad size of three",
     {{"/surfaces/1/quad/size", {1, 1, 1}}},
     "surfaces[1].quad.size",
     "[width, depth]"},
    {"zero quad normal",
     {{"/surfaces/1/quad/normal", {0, 0, 0}}},
     "surfaces[1].quad.normal",
     "zero length"},
    {"zero scale", {{"/surfaces/1/transform/scale", 0}}, "surfaces[1].transform.scale", "> 0"},
    {"non-uniform sphere scale",
     {{"/surfaces/2/transform/scale", {1, 2, 1}}},
     "surfaces[2].transform.scale",
     "uniform"},
    {"zero rotation axis",
     {{"/surfaces/1/transform/rotate_deg", {{"axis", {0, 0, 0}}, {"angle", 1}}}},
     "surfaces[1].transform.rotate_deg.axis",
     "zero length"},
    {"unknown transform key",
     {{"/surfaces/1/transform/translation", {0, 0, 0}}},
     "surfaces[1].transform.translation",
     "did you mean 'translate'"},
    {"duplicate surface name",
     {{"/surfaces/1/name", "room"}},
     "surfaces[1].name",
     "duplicate surface name 'room'"},
    {"missing surface name", {{"/surfaces/1/name", kErase}}, "surfaces[1].name", "required"},
    {"unknown surface key", {{"/surfaces/0/colour", "red"}}, "surfaces[0].colour", "unknown key"},
    // cameras
    {"fov of 180", {{"/cameras/main/fov_deg", 180}}, "cameras.main.fov_deg", "(0, 180)"},
    {"look_at at the eye",
     {{"/cameras/main/look_at", {0, 1.5, 4.5}}},
     "cameras.main.look_at",
     "differ"},
    {"up along the view", {{"/cameras/main/up", {0, -0.5, -4.5}}}, "cameras.main.up", "parallel"},
    {"unknown camera type", {{"/cameras/probe/type", "fisheye"}}, "cameras.probe.type", "fisheye"},
    {"fov on an equirect",
     {{"/cameras/probe/fov_deg", 90}},
     "cameras.probe.fov_deg",
     "unknown key"},
    // capture region
    {"empty region", {{"/capture_region/max/0", -1}}, "capture_region.max[0]", "empty"},
    {"inverted region", {{"/capture_region/max/2", -2}}, "capture_region.max[2]", "empty"},
    {"region outside the room",
     {{"/capture_region/max", {1, 5, 1}}},
     "capture_region",
     "not inside"},
    {"region without surfaces", {{"/surfaces", json::array()}}, "capture_region", "not inside"},
    {"region through the ball",
     {{"/capture_region/max", {3, 2, 3}}},
     "capture_region",
     "surface 'ball'"},
    {"region through a triangle",
     {{"/capture_region/min/1", 0.005}},
     "capture_region",
     "surface 'mat'"},
    {"light inside the region",
     {{"/lights/0/position", {0, 1, 0}}},
     "lights[0].position",
     "capture region"},
    {"rect light crossing the region",
     {{"/lights/2/position", {-1.2, 1.5, 0}}, {"/lights/2/direction", {0, 0, 1}}},
     "lights[2].position",
     "capture region"},
    {"region key typo",
     {{"/capture_region/mx", {1, 1, 1}}},
     "capture_region.mx",
     "did you mean 'max'"},
    // top level
    {"unknown top-level key", {{"/lihgts", json::array()}}, "lihgts", "did you mean 'lights'"},
    {"missing name", {{"/name", kErase}}, "name", "required"},
    {"missing surfaces", {{"/surfaces", kErase}}, "surfaces", "required"},
    {"surfaces not a list", {{"/surfaces", 1}}, "surfaces", "array"},
    {"not an object", {{"", json::array()}}, "", "object"},
};

INSTANTIATE_TEST_SUITE_P(SceneLoader, RejectedScene, testing::ValuesIn(kBadScenes),
                         [](const testing::TestParamInfo<BadScene>& p) {
                           std::string name;
                           for (const char* c = p.param.what; *c != '\0'; ++c) {
                             name += std::isalnum(static_cast<unsigned char>(*c)) ? *c : '_';
                           }
                           return name;
                         });

json& L(json& j, std::size_t i) {
  return j["lights"][i];
}
json& M(json& j, const char* name) {
  return j["materials"][name];
}

TEST(SceneLoader, AcceptsWhatTheErrorCasesBorderOn) {
  // Bounds that are allowed: albedo just under 1, f0 of exactly 1, cone of 180°, falloff 0,
  // a region touching a surface from outside, tangent not given.
  json j = base_scene();
  M(j, "wall")["albedo"] = 0.999;
  M(j, "metal")["f0"] = 1;
  L(j, 1)["cone_angle_deg"] = 180;
  L(j, 1)["falloff"] = 0;
  L(j, 2).erase("tangent");
  L(j, 0)["intensity"] = 0;
  j["capture_region"]["min"][1] = 0.01;  // resting on the mat
  const Scene scene = parse_scene(j, testing::TempDir());
  const Light* panel = scene.find_light("panel");
  EXPECT_NEAR(glm::dot(panel->tangent, panel->direction), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::length(panel->tangent), 1.0f, 1e-6f);
}

// ---------------------------------------------------------------- files

TEST(SceneLoader, LoadPrefixesTheFileAndKeepsTheBareField) {
  json j = base_scene();
  L(j, 1)["radius"] = 0;
  const auto path = temp_path("bad-radius.json");
  write_file(path, j.dump(2));
  try {
    load_scene(path);
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "lights[1].radius");
    EXPECT_EQ(std::string(e.what()), path.string() + ": lights[1].radius: must be > 0 (got 0)");
  }
}

TEST(SceneLoader, SyntaxErrorsOverflowAndDuplicateKeysAreRejected) {
  struct Case {
    std::string text;
    std::string field;
    std::string message;
  };
  const std::string ok = base_scene().dump();
  const Case cases[] = {
      {"{\"name\": \"x\",", "", "invalid JSON"},
      {"", "", "invalid JSON"},
      // JSON cannot hold NaN; a huge literal is its way to smuggle in infinity.
      {R"({"name": "x", "materials": {}, "surfaces": [], "lights": [{"radius": 1e999}]})", "",
       "invalid JSON"},
      {R"({"name": "a", "name": "b"})", "name", "duplicate key"},
      {R"({"name": "x", "lights": [{"id": "a"}, {"id": "b", "radius": 1, "radius": 2}]})",
       "lights[1].radius", "duplicate key"},
      {R"({"m": {"a": [1, {"k": 1}], "b": [[0], {"k": 1, "k": 2}]}})", "m.b[1].k", "duplicate key"},
  };
  for (const Case& c : cases) {
    const auto path = temp_path("syntax.json");
    write_file(path, c.text);
    try {
      load_scene(path);
      ADD_FAILURE() << "accepted: " << c.text;
    } catch (const SceneError& e) {
      EXPECT_EQ(e.field(), c.field) << c.text << "\n" << e.what();
      EXPECT_NE(e.message().find(c.message), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind(path.string() + ": ", 0), 0u) << e.what();
    }
  }
}

TEST(SceneLoader, MissingSceneFileIsASceneErrorNamingIt) {
  const auto path = temp_path("there-is-no-scene.json");
  try {
    load_scene(path);
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_NE(std::string(e.what()).find("there-is-no-scene.json"), std::string::npos);
  }
}

TEST(SceneLoader, ObjAndTextureResolveRelativeToTheSceneAndFeedTheHash) {
  const auto dir = temp_path("scene-with-files");
  std::filesystem::create_directories(dir / "meshes");
  const std::string obj = "v 3 0 3\nv 4 0 3\nv 3 1 3\nf 1 2 3\n";
  write_file(dir / "meshes/tri.obj", obj);
  Image texture(2, 2, Rgb(0.25f));
  write_exr(dir / "checker.exr", texture);

  json j = base_scene();
  j["surfaces"].push_back({{"name", "tri"}, {"material", "tex"}, {"obj", "meshes/tri.obj"}});
  M(j, "tex") = {{"type", "lambertian"}, {"texture", "checker.exr"}, {"tint", 0.5}};
  const std::string text = j.dump(2);
  write_file(dir / "scene.json", text);

  const Scene scene = load_scene(dir / "scene.json");
  const Surface& tri = surface(scene, "tri");
  EXPECT_EQ(tri.mesh.triangle_count(), 1u);
  EXPECT_FLOAT_EQ(tri.mesh.area(), 0.5f);
  EXPECT_EQ(material_of(scene, "tri"), "tex");
  // Hash = FNV-1a over the scene bytes, then referenced files in order of reference
  // (materials come before surfaces).
  const std::string exr = read_file(dir / "checker.exr");
  EXPECT_EQ(scene.source_hash, fnv1a64_hex(text + exr + obj));

  // Changing a referenced file changes the hash, and nothing else does.
  EXPECT_EQ(load_scene(dir / "scene.json").source_hash, scene.source_hash);
  write_file(dir / "meshes/tri.obj", obj + "# edited\n");
  EXPECT_NE(load_scene(dir / "scene.json").source_hash, scene.source_hash);

  // A texture with negative texels is rejected.
  write_exr(dir / "checker.exr", Image(2, 2, Rgb(-1.0f)));
  try {
    load_scene(dir / "scene.json");
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "materials.tex.texture");
  }
}

TEST(SceneLoader, PngTextureLoads) {
  const auto dir = temp_path("png-texture");
  std::filesystem::create_directories(dir);
  write_png(dir / "t.png", Image(4, 2, Rgb(0.5f)));
  json j = base_scene();
  M(j, "wall") = {{"type", "lambertian"}, {"texture", (dir / "t.png").string()}};  // absolute
  const Scene scene = parse_scene(j, "/nonexistent-base-dir");
  const Rgb a = scene.materials.at(surface(scene, "room").material)->diffuse_albedo(Vec2(0.5f));
  EXPECT_NEAR(a.r, 0.5f, 0.01f);
}

}  // namespace
}  // namespace tilf
