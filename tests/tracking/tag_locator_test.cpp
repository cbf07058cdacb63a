// A probe stand's tag located by the tracker camera (tilf capture probes --pose tag:ID):
// synthetic footage (the generator's own path) of a tag at a known position, a few metres
// from the camera, seen nearly squarely as a stand's tag faces the tracker.
#include <gtest/gtest.h>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/render/mesh.hpp>
#include <tilf/tracking/footage_markers.hpp>
#include <tilf/tracking/tag_locator.hpp>

#include <cmath>
#include <cstdio>
#include <tuple>

namespace tilf::tracking {
namespace {

struct StandShot {
  TrackingConfig config;
  std::vector<capture::Frame> frames;
};

// Frames of 1280 × 720 with tag `id` (0.2 m) centred at `at`, its face towards the camera at
// `eye` turned by `tilt` about the vertical (the stand is not aimed exactly).
StandShot stand_shot(const Vec3& at, const Vec3& eye, float tilt_deg, int frames) {
  Scene scene;
  scene.materials.push_back(make_lambertian(Rgb(0.5f)));
  scene.material_names.push_back("grey");
  Surface floor;
  floor.name = "floor";
  floor.mesh = make_quad(20.0f, 20.0f);
  scene.surfaces.push_back(floor);
  // The tag rides on a (dark) light with zero offset, so the light's position is its centre.
  Light stand;
  stand.id = "stand";
  stand.type = LightType::Point;
  stand.position = at;
  const Vec3 away = glm::normalize(at - eye);
  const float a = glm::radians(tilt_deg);
  stand.direction = Vec3(std::cos(a) * away.x - std::sin(a) * away.z, away.y,
                         std::sin(a) * away.x + std::cos(a) * away.z);
  stand.emission = Rgb(1e-6f);
  scene.lights.push_back(stand);
  const Camera camera = Camera::look_at(eye, at, Vec3(0, 1, 0), glm::radians(60.0f));

  StandShot s;
  s.config.camera.intrinsics = intrinsics_from_fov(camera.fov_y, 1280, 720);
  s.config.camera.pose = CameraPose::look_at(eye, at, Vec3(0, 1, 0));
  MarkerConfig m;  // for the footage only: how the tag is drawn on the stand
  m.id = 11;
  m.light = "stand";
  m.size = 0.2f;
  m.light_direction = Vec3(0, 0, 1);  // the tag's face towards the camera
  m.patch.radius = 0.0f;
  s.config.markers.push_back(m);
  capture::Trajectory tr;
  tr.duration = frames / 30.0;
  capture::FootageSettings fs;
  fs.width = 1280;
  fs.height = 720;
  fs.spp = 1;
  fs.max_depth = 1;
  fs.static_background = true;
  fs.noise = 1.0;
  fs.lamp_radiance = 0.0;
  capture::FootageRenderer renderer(scene, camera, marker_mounts(s.config), tr, fs);
  for (int i = 0; i < renderer.frame_count(); ++i) {
    capture::Frame f;
    f.width = 1280;
    f.height = 720;
    f.pixels = renderer.render_frame(i);
    s.frames.push_back(std::move(f));
  }
  s.config.markers.clear();  // the stand's tag is no light: located by id and size alone
  s.config.marker_size = 0.2f;
  return s;
}

const Vec3 kEye(0.0f, 2.2f, 0.0f);
const Vec3 kNear(0.4f, 1.2f, -3.0f), kFar(-1.5f, 1.0f, -4.0f);

// One frame of the stand 3.2 m away, shared by the tests (a 1280 x 720 render).
const StandShot& near_shot() {
  static const StandShot s = stand_shot(kNear, kEye, 10.0f, 1);
  return s;
}

TEST(TagLocator, AStandTagAFewMetresAwayIsLocatedWithinACentimetre) {
  const StandShot far = stand_shot(kFar, kEye, 25.0f, 1);
  for (const auto& [shot, at, tilt] :
       {std::tuple{&near_shot(), kNear, 10.0f}, std::tuple{&far, kFar, 25.0f}}) {
    const TagLocation loc = locate_tag(shot->config, shot->frames, 11);
    const float error = glm::length(loc.position - at);
    std::printf("tag at %.2f m, tilted %.0f deg: error %.1f mm, %.2f px reprojection\n",
                loc.distance, tilt, 1e3 * error, loc.reprojection);
    EXPECT_EQ(loc.frames, 1);
    EXPECT_NEAR(loc.distance, glm::length(at - kEye), 0.02);
    EXPECT_LT(error, 0.01f);
  }
}

TEST(TagLocator, ATagNoFrameSeesIsAnErrorNamingIt) {
  const StandShot& s = near_shot();
  try {
    locate_tag(s.config, s.frames, 12);
    FAIL() << "located";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("tag 12 (tag36h11) is in none of the tracker's 1 frames"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(locate_tag(s.config, {}, 11), std::invalid_argument);
  // An offset in the tag's frame moves the point by its length, wherever the tag points.
  const TagLocation centre = locate_tag(s.config, s.frames, 11);
  const TagLocation ball = locate_tag(s.config, s.frames, 11, 0.0, Vec3(0.0f, -0.15f, 0.05f));
  EXPECT_NEAR(glm::length(ball.position - centre.position), std::hypot(0.15f, 0.05f), 1e-4f);
}

}  // namespace
}  // namespace tilf::tracking
