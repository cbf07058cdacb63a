// Objects lit by the ILF (the glue of ilf/object_render.hpp): direct light comes from the light
// models, never from the table; objects must lie in the ILF's region; snapshots bring their
// lights. A tiny studio capture keeps it fast.
#include <gtest/gtest.h>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/renderer.hpp>

#include <cstring>
#include <filesystem>
#include <memory>

#include "probe_fixture.hpp"

namespace tilf {
namespace {

const std::filesystem::path kStudio =
    std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio";

struct TinyCapture {
  Scene room = load_scene(kStudio / "scene.json");
  ObjectSet objects = load_objects(kStudio / "objects.json");
  std::shared_ptr<const ilf::Ilf> capture;
  EmbreeDevice device;

  TinyCapture() {
    const BlackIncidentLight black;
    const RenderScene rs(device, room);
    const PathTracer tracer(rs, black);
    const auto probes = capture::render_probes(
        tracer, capture::probe_grid(room.capture_region, {2, 1, 2}), {32, 16, 4, 1});
    ilf::BuildOptions o;
    o.representation = ilf::Representation::Table;  // the test paints the table's lamp entries
    o.face_res = 8;
    o.dir_res = 8;
    capture = std::make_shared<const ilf::Ilf>(ilf::build_ilf(probes, room, room.lights, o));
  }
};

const TinyCapture& tiny() {
  static const TinyCapture t;
  return t;
}

bool same_bits(const Image& a, const Image& b) {
  return a.width == b.width && a.height == b.height &&
         std::memcmp(a.pixels.data(), b.pixels.data(), a.size() * sizeof(Rgb)) == 0;
}

Image render(const ilf::IlfObjectRenderer& r, const Camera& cam) {
  RenderSettings s;
  s.width = 32;
  s.height = 20;
  return render_image(r.renderer(), cam, s, 4);
}

TEST(IlfObjectRender, DirectLightNeverComesFromTheTable) {
  const TinyCapture& t = tiny();
  // The entries that see a lamp hold its direct light; make it absurd: it must not show.
  auto bright = std::make_shared<ilf::Ilf>(*t.capture);
  std::size_t lamp_entries = 0;
  for (std::size_t e = 0; e < bright->table.size(); ++e) {
    if (bright->hits[e].kind != ilf::HitKind::Light) continue;
    bright->table[e] = Rgb(1e9f);
    ++lamp_entries;
  }
  ASSERT_GT(lamp_entries, 0u);
  const ilf::IlfObjectRenderer plain(t.device, t.room, t.objects, t.capture);
  const ilf::IlfObjectRenderer absurd(t.device, t.room, t.objects, bright);
  for (const char* camera : {"closeup", "main"}) {
    const Camera cam = t.objects.scene.cameras.count(camera) ? t.objects.scene.cameras.at(camera)
                                                             : t.room.cameras.at(camera);
    const Image a = render(plain, cam);
    EXPECT_TRUE(same_bits(a, render(absurd, cam))) << camera;
    for (const Rgb& p : a.pixels)
      ASSERT_TRUE(is_finite(p));
  }
}

TEST(IlfObjectRender, ObjectsOutsideTheIlfRegionAreRejectedByName) {
  const TinyCapture& t = tiny();
  ObjectSet moved = t.objects;
  moved.scene.surfaces[1].sphere.center.y += 0.3f;  // the mirror ball now pokes out of the top
  try {
    const ilf::IlfObjectRenderer r(t.device, t.room, moved, t.capture);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects[1]");
    EXPECT_NE(e.message().find("mirror-ball"), std::string::npos) << e.what();
  }
}

TEST(IlfObjectRender, SnapshotsBringTheirLightModels) {
  const TinyCapture& t = tiny();
  ilf::DcpOptions o;
  o.upoints = 256;
  ilf::Dcp dcp(t.capture, t.room, current_light_state(t.room), o);
  LightChange c;
  c.id = "spot";
  c.position = Vec3(1.0f, 2.8f, 1.5f);
  dcp.apply(LightState{{c}});
  const ilf::IlfObjectRenderer r(t.device, t.room, t.objects, dcp.snapshot());
  const Light* spot = nullptr;
  for (const Light& l : r.renderer().local_scene().scene().lights)
    if (l.id == "spot") spot = &l;
  ASSERT_NE(spot, nullptr);
  EXPECT_EQ(spot->position, Vec3(1.0f, 2.8f, 1.5f));
  for (const Rgb& p : render(r, t.objects.scene.cameras.at("closeup")).pixels)
    ASSERT_TRUE(is_finite(p));
}

TEST(IlfObjectRender, TheIlfGivesTheRoomAndTheCapturedState) {
  ilf::Ilf ilf;
  EXPECT_FALSE(ilf::recorded_scene_path(ilf));
  const Scene room = load_scene(kStudio / "scene.json");
  EXPECT_EQ(ilf::capture_light_state(ilf, room).lights.size(), room.lights.size());
  ilf.scene_path = (kStudio / "scene.json").string();
  ilf.capture.light_state = read_light_state({{"lights", {{{"id", "spot"}, {"intensity", 0.5}}}}});
  EXPECT_EQ(*ilf::recorded_scene_path(ilf), kStudio / "scene.json");
  const LightState s = ilf::capture_light_state(ilf, room);
  ASSERT_EQ(s.lights.size(), 1u);
  EXPECT_EQ(*s.lights[0].intensity, 0.5f);
  // Checked against the room when read: a light the room lacks is named.
  ilf.capture.light_state = read_light_state({{"lights", {{{"id", "nope"}}}}});
  EXPECT_THROW((void)ilf::capture_light_state(ilf, room), UnknownLightError);
}

}  // namespace
}  // namespace tilf
