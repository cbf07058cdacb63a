// Marker → light offsets measured (tilf calibrate lights): synthetic footage of a lamp whose
// marker hangs at a known offset and turn, seen by a calibrated camera; the offsets recovered
// from the frames and the scene's light against the ones the footage was drawn with.
#include <gtest/gtest.h>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/render/mesh.hpp>
#include <tilf/tracking/footage_markers.hpp>
#include <tilf/tracking/light_offsets.hpp>

#include <glm/geometric.hpp>

namespace tilf::tracking {
namespace {

TEST(LightOffsets, MarkerOffsetAndTurnFromFootageAndTheScenesLight) {
  Scene scene;
  scene.materials.push_back(make_lambertian(Rgb(0.5f)));
  scene.material_names.push_back("grey");
  Surface floor;
  floor.name = "floor";
  floor.mesh = make_quad(20.0f, 20.0f);
  scene.surfaces.push_back(floor);
  const Vec3 eye(0.0f, 2.0f, 0.0f);
  Light lamp;
  lamp.id = "lamp";
  lamp.type = LightType::Spot;
  lamp.position = Vec3(0.3f, 2.1f, -2.4f);
  lamp.direction = glm::normalize(Vec3(0.2f, -0.5f, -1.0f));
  lamp.emission = Rgb(1e-6f);
  scene.lights.push_back(lamp);
  const Camera camera = Camera::look_at(eye, lamp.position, Vec3(0, 1, 0), glm::radians(60.0f));

  TrackingConfig config;
  config.camera.intrinsics = intrinsics_from_fov(camera.fov_y, 1280, 720);
  config.camera.pose = pose_of(camera);
  MarkerConfig m;
  m.id = 4;
  m.light = "lamp";
  m.size = 0.16f;
  m.light_offset = Vec3(0.05f, -0.12f, 0.06f);
  m.light_direction = glm::normalize(Vec3(0.25f, 0.3f, 0.92f));
  m.patch.radius = 0.0f;
  config.markers.push_back(m);

  capture::Trajectory tr;
  tr.duration = 4 / 30.0;
  capture::FootageSettings fs;
  fs.width = 1280;
  fs.height = 720;
  fs.spp = 1;
  fs.max_depth = 1;
  fs.static_background = true;
  fs.lamp_radiance = 0.0;
  capture::FootageRenderer renderer(scene, camera, marker_mounts(config), tr, fs);
  std::vector<capture::Frame> frames;
  for (int i = 0; i < renderer.frame_count(); ++i) {
    capture::Frame f;
    f.width = 1280;
    f.height = 720;
    f.pixels = renderer.render_frame(i);
    frames.push_back(std::move(f));
  }

  // What the user would have typed is unknown to the measurement.
  TrackingConfig blank = config;
  blank.markers[0].light_offset = Vec3(0.0f);
  blank.markers[0].light_direction = Vec3(0, 0, 1);
  const std::vector<MeasuredOffset> r = measure_light_offsets(blank, frames, scene.lights);
  ASSERT_EQ(r.size(), 1u);
  const float doff = glm::length(r[0].light_offset - m.light_offset);
  const float ddir = glm::degrees(
      std::acos(std::clamp(glm::dot(r[0].light_direction, m.light_direction), -1.0f, 1.0f)));
  std::printf(
      "marker %d: offset (%.4f %.4f %.4f) vs (%.4f %.4f %.4f): %.2f mm; direction "
      "%.2f° off; %d frames, %.3f px, ambiguity %.1f\n",
      r[0].id, r[0].light_offset.x, r[0].light_offset.y, r[0].light_offset.z, m.light_offset.x,
      m.light_offset.y, m.light_offset.z, 1e3f * doff, ddir, r[0].frames, r[0].rms_px,
      r[0].ambiguity);
  EXPECT_EQ(r[0].frames, 4);
  // A 16 cm tag 2.5 m away turns within a few degrees (TagPose's own test allows 5°); below
  // the tracker's direction threshold (3°), the offset within 1 cm.
  EXPECT_LT(doff, 0.01f);
  EXPECT_LT(ddir, 3.0f);
  EXPECT_GT(r[0].ambiguity, 1.0);

  // A marker no frame shows, and a light the scene lacks: errors naming them.
  TrackingConfig unseen = blank;
  unseen.markers[0].id = 9;
  EXPECT_THROW(measure_light_offsets(unseen, frames, scene.lights), std::runtime_error);
  TrackingConfig no_light = blank;
  no_light.markers[0].light = "ghost";
  try {
    measure_light_offsets(no_light, frames, scene.lights);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "marker 4: light 'ghost' is not in the scene");
  }
}

}  // namespace
}  // namespace tilf::tracking
