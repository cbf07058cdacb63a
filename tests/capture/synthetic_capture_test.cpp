#include <gtest/gtest.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/latlong.hpp>

#include <cstring>
#include <filesystem>
#include <fstream>

namespace tilf::capture {
namespace {

Bounds3 region() {
  Bounds3 b;
  b.lo = Vec3(-5, 0.5f, -5);
  b.hi = Vec3(5, 2, 5);
  return b;
}

TEST(ProbeGrid, CellCentresFillTheRegion) {
  const auto p = probe_grid(region(), {5, 2, 5});
  ASSERT_EQ(p.size(), 50u);
  const auto near = [](const Vec3& a, const Vec3& b) { return glm::length(a - b) < 1e-5f; };
  EXPECT_TRUE(near(p.front(), Vec3(-4, 0.875f, -4)));  // cells of 2 x 0.75 x 2 m
  EXPECT_TRUE(near(p.back(), Vec3(4, 1.625f, 4)));
  EXPECT_TRUE(near(p[1], Vec3(-2, 0.875f, -4)));  // x fastest
  const auto centre = probe_grid(region(), {1, 1, 1});
  ASSERT_EQ(centre.size(), 1u);
  EXPECT_EQ(centre[0], Vec3(0, 1.25f, 0));
  EXPECT_THROW(probe_grid(region(), {0, 1, 1}), std::invalid_argument);
}

struct BulbScene {
  EmbreeDevice device;
  RenderScene scene;
  BlackIncidentLight black;
  PathTracer tracer;
  static Scene make() {
    Scene sc;
    Light l;
    l.id = "bulb";
    l.position = Vec3(3, 1.25f, 0);
    l.radius = 0.6f;  // 0.2 rad: covers whole 64x32 pixels around +X
    l.emission = Rgb(2.0f);
    sc.lights.push_back(l);
    sc.capture_region = region();
    return sc;
  }
  BulbScene() : scene(device, make()), tracer(scene, black) {}
};

TEST(SyntheticCapture, WritesImagesAndAManifestThatReadsBack) {
  const BulbScene bulb;
  const auto dir = std::filesystem::path(testing::TempDir()) / "capture";
  std::filesystem::remove_all(dir);
  ProbeManifest base;
  base.scene = "bulb";
  base.scene_hash = "abc";
  base.capture_region = region();
  base.light_state = {{"lights", nlohmann::json::array()}};
  const ProbeSettings settings{32, 16, 4, 7};
  const auto positions = probe_grid(region(), {2, 1, 2});
  const ProbeManifest written = capture_probes(bulb.tracer, positions, settings, base, dir);
  const ProbeManifest read = read_probe_manifest(dir / "probes.json");
  ASSERT_EQ(read.probes.size(), 4u);
  EXPECT_EQ(read.scene_hash, "abc");
  EXPECT_EQ(read.capture_region.hi, region().hi);
  for (std::size_t i = 0; i < 4; ++i) {
    EXPECT_EQ(read.probes[i].position, positions[i]);
    EXPECT_EQ(read.probes[i].width, 32);
    EXPECT_EQ(read.probes[i].spp, 4);
    const Image img = read_exr(dir / read.probes[i].image);
    EXPECT_EQ(img.width, 32);
    EXPECT_EQ(img.height, 16);
  }
}

TEST(SyntheticCapture, ProbeSeesTheBulbInItsDirectionAndIsReproducible) {
  const BulbScene bulb;
  const ProbeSettings settings{64, 32, 8, 3};
  const Vec3 at(0, 1.25f, 0);
  const Image a = render_probe(bulb.tracer, at, settings, 5);
  const Image b = render_probe(bulb.tracer, at, settings, 5);
  EXPECT_EQ(std::memcmp(a.pixels.data(), b.pixels.data(), a.size() * sizeof(Rgb)), 0);
  const Vec2 uv = latlong_uv(Vec3(1, 0, 0));  // the bulb is along +X
  const Rgb seen = a.at(static_cast<int>(uv.x * 64), static_cast<int>(uv.y * 32));
  EXPECT_NEAR(seen.r, 2.0f / (kPi * 0.36f), 1e-3f);
  EXPECT_EQ(a.at(0, 16), Rgb(0.0f));  // -Z: nothing there
  EXPECT_THROW(render_probe(bulb.tracer, at, ProbeSettings{64, 64, 8, 3}), std::invalid_argument);
}

TEST(ProbeManifest, BadManifestsNameTheField) {
  const auto path = std::filesystem::path(testing::TempDir()) / "bad-probes.json";
  const auto expect_field = [&](const std::string& text, const std::string& field) {
    std::ofstream(path) << text;
    try {
      read_probe_manifest(path);
      FAIL() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  expect_field("{", "not valid JSON");
  expect_field(R"({"format": "other", "version": 1})", "format");
  expect_field(R"({"format": "tilf-probes", "version": 9})", "version");
  expect_field(
      R"({"format": "tilf-probes", "version": 1, "capture_region": {"min": [0,0,0], "max": [1,1]}})",
      "capture_region.max");
  expect_field(
      R"({"format": "tilf-probes", "version": 1, "capture_region": {"min": [0,0,0], "max": [1,1,1]},
                  "probes": [{"image": "a.exr", "position": [0, "x", 0]}]})",
      "probes[0].position[1]");
}

// Found by tests/fuzz (probe_manifest): a width of 1e10 was converted to int with undefined
// behaviour (UBSan: "1e+10 is outside the range of representable values of type 'int'"), 2.5
// was truncated to 2, and a field of the wrong type escaped as a json::type_error naming no
// field. Each is now a runtime_error naming the field.
TEST(ProbeManifest, NumbersAndTypesAreCheckedPerField) {
  const auto path = std::filesystem::path(testing::TempDir()) / "bad-probe-numbers.json";
  const std::string head =
      R"({"format": "tilf-probes", "version": 1, "capture_region": {"min": [0,0,0], "max": [1,1,1]},
          "probes": [{"image": "a.exr", "position": [0, 0, 0], )";
  const auto expect_field = [&](const std::string& text, const std::string& field) {
    std::ofstream(path) << text;
    try {
      read_probe_manifest(path);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(field), std::string::npos) << e.what();
    }
  };
  expect_field(head + R"("width": 1e10}]})", "probes[0].width");
  expect_field(head + R"("height": 2.5}]})", "probes[0].height");
  expect_field(head + R"("spp": -1e300}]})", "probes[0].spp");
  expect_field(head + R"("seed": -1}]})", "probes[0].seed");
  expect_field(head + R"("id": "7"}]})", "probes[0].id");
  expect_field(head + R"("image": 3}]})", "probes[0].image");
  expect_field(R"({"format": 1})", "format");
  expect_field(R"({"format": "tilf-probes", "version": 1e10})", "version");
  expect_field(R"({"format": "tilf-probes", "version": 1, "capture_region": [0]})",
               "capture_region");
  expect_field(R"({"format": "tilf-probes", "version": 1, "capture_region": {"min": [0,0,0],
                   "max": [1,1,1]}, "probes": [7]})",
               "probes[0]");
  expect_field("[1]", "(the document)");
  // Integral values of either JSON number kind are still read.
  std::ofstream(path) << head + R"("width": 64.0, "height": 32, "seed": 18446744073709551615}]})";
  const ProbeManifest m = read_probe_manifest(path);
  ASSERT_EQ(m.probes.size(), 1u);
  EXPECT_EQ(m.probes[0].width, 64);
  EXPECT_EQ(m.probes[0].height, 32);
  EXPECT_EQ(m.probes[0].seed, 18446744073709551615ull);
}

}  // namespace
}  // namespace tilf::capture
