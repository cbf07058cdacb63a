#include <gtest/gtest.h>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/tracking/camera_model.hpp>
#include <tilf/tracking/footage_markers.hpp>
#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/tag_pose.hpp>

#include <glm/matrix.hpp>

namespace tilf::tracking {
namespace {

// A camera at the origin looking down -Z, a tag of known pose in front of it, projected.
std::array<glm::dvec2, 4> project_tag(const CameraIntrinsics& k, const TagPose& pose, double size) {
  const double h = size / 2;
  const glm::dvec3 obj[4] = {{-h, h, 0}, {h, h, 0}, {h, -h, 0}, {-h, -h, 0}};
  std::array<glm::dvec2, 4> out;
  for (int i = 0; i < 4; ++i)
    out[i] = project(k, pose.to_camera(obj[i]));
  return out;
}

glm::dmat3 rot_y(double deg) {
  const double a = glm::radians(deg);
  return glm::dmat3(glm::dvec3(std::cos(a), 0, -std::sin(a)), glm::dvec3(0, 1, 0),
                    glm::dvec3(std::sin(a), 0, std::cos(a)));
}

TEST(CameraModel, UndistortInvertsProjectAndScalingKeepsTheImageEdges) {
  CameraIntrinsics k = intrinsics_from_fov(glm::radians(60.0f), 640, 480);
  k.distortion = {-0.2, 0.05, 0.001, -0.002, 0.0};
  const glm::dvec3 p(0.3, -0.2, 1.0);
  const glm::dvec2 d = project(k, p);
  const glm::dvec2 u = undistort_pixel(k, d);
  EXPECT_NEAR(u.x, k.fx * 0.3 + k.cx, 1e-6);
  EXPECT_NEAR(u.y, k.fy * -0.2 + k.cy, 1e-6);
  const CameraIntrinsics half = k.scaled_to(320, 240);
  EXPECT_DOUBLE_EQ(half.cx, 159.5);
  EXPECT_DOUBLE_EQ(half.fx, k.fx / 2);
  EXPECT_THROW(k.scaled_to(640, 360), std::invalid_argument);
}

TEST(TagPose, BothSolutionsAndTheTrueOneFromExactCorners) {
  const CameraIntrinsics k = intrinsics_from_fov(glm::radians(60.0f), 640, 480);
  TagPose truth;
  truth.rotation = rot_y(25.0);
  truth.translation = {0.1, -0.05, 1.5};
  const auto corners = project_tag(k, truth, 0.16);
  const auto poses = estimate_tag_poses(corners, k, 0.16);
  ASSERT_EQ(poses.size(), 2u);
  EXPECT_LT(poses[0].reprojection_error, 1e-6);
  EXPECT_NEAR(glm::length(poses[0].translation - truth.translation), 0.0, 1e-6);
  EXPECT_LT(rotation_angle(poses[0].rotation, truth.rotation), 1e-6);
  // The other solution is the mirrored tilt, a worse fit.
  EXPECT_GT(rotation_angle(poses[1].rotation, truth.rotation), glm::radians(10.0));
  // libapriltag's homography + orthogonal iteration agrees.
  const auto at = estimate_tag_pose_apriltag(corners, k, 0.16);
  ASSERT_TRUE(at);
  EXPECT_NEAR(glm::length(at->translation - truth.translation), 0.0, 1e-4);
  EXPECT_LT(rotation_angle(at->rotation, truth.rotation), 1e-3);
}

TEST(TagPose, TrackStaysOnItsSolutionUntilTheOtherIsClearlyBetter) {
  PoseTrack track(1.5, 0.1, 0.5);
  TagPose a, b;
  a.rotation = rot_y(8.0);
  b.rotation = rot_y(-8.0);
  a.reprojection_error = 0.10;
  b.reprojection_error = 0.12;
  EXPECT_EQ(track.choose({a, b}).index, 0u);  // first: the better fit
  // b now fits slightly better, frame after frame (ambiguous): the track holds a.
  a.reprojection_error = 0.12;
  b.reprojection_error = 0.10;
  for (int i = 0; i < 20; ++i) {
    const auto c = track.choose({b, a});
    EXPECT_TRUE(c.ambiguous);
    EXPECT_EQ(c.index, 1u);  // still a, whatever the order
  }
  // a clearly wrong fit flips the track at once.
  a.reprojection_error = 1.5;
  const auto c = track.choose({b, a});
  EXPECT_EQ(c.index, 0u);
  EXPECT_TRUE(c.switched);
}

// A tag rendered through synthetic footage (the generator's own path) at a known pose: the
// marker sits on a light with zero offset, so the light's position is the tag's centre.
TEST(TagPose, SyntheticTagImageGivesTheKnownPose) {
  Scene scene;
  scene.materials.push_back(make_lambertian(Rgb(0.5f)));
  scene.material_names.push_back("grey");
  Surface floor;
  floor.name = "floor";
  floor.mesh = make_quad(10.0f, 10.0f);
  scene.surfaces.push_back(floor);
  Light light;
  light.id = "lamp";
  light.type = LightType::Point;
  light.position = Vec3(0.2f, 1.6f, -2.0f);
  light.direction = glm::normalize(Vec3(0.3f, -1.0f, 0.2f));
  light.emission = Rgb(5.0f);
  scene.lights.push_back(light);
  const Vec3 eye(0.0f, 1.5f, 0.0f);
  const Camera camera =
      Camera::look_at(eye, Vec3(0.0f, 1.5f, -2.0f), Vec3(0, 1, 0), glm::radians(60.0f));

  TrackingConfig cfg;
  cfg.camera.intrinsics = intrinsics_from_fov(camera.fov_y, 640, 480);
  cfg.camera.pose = CameraPose::look_at(eye, Vec3(0.0f, 1.5f, -2.0f), Vec3(0, 1, 0));
  MarkerConfig m;
  m.id = 7;
  m.light = "lamp";
  m.size = 0.2f;
  m.light_direction = glm::normalize(Vec3(0.0f, 0.5f, -1.0f));
  m.patch.offset = Vec3(0.18f, 0.0f, 0.0f);
  m.patch.radius = 0.03f;
  cfg.markers.push_back(m);
  cfg.thresholds.confirm_frames = 1;

  capture::Trajectory tr;
  tr.duration = 1.0 / 30.0;
  capture::FootageSettings fs;
  fs.width = 640;
  fs.height = 480;
  fs.spp = 1;
  fs.max_depth = 1;
  fs.noise = 0.5;
  fs.lamp_radiance = 0.0;
  capture::FootageRenderer renderer(scene, camera, marker_mounts(cfg), tr, fs);
  const auto pixels = renderer.render_frame(0);

  LightTracker tracker(cfg);
  const auto result = tracker.process(GrayView{640, 480, 640, pixels.data()}, 0);
  ASSERT_EQ(result.sightings.size(), 1u);
  const auto& obs = result.sightings[0].observation;
  // 2 m away, 50 px wide and fronto-parallel: ~0.3 % of the distance (docs/tracking.md).
  EXPECT_LT(glm::length(obs.position - light.position), 0.01f)
      << obs.position.x << " " << obs.position.y << " " << obs.position.z;
  EXPECT_GT(glm::dot(obs.direction, light.direction), std::cos(glm::radians(5.0f)));
  ASSERT_TRUE(obs.intensity);
  EXPECT_NEAR(*obs.intensity, 1.0f, 1e-6f);  // the reference frame itself
  ASSERT_EQ(result.events.size(), 1u);
  EXPECT_EQ(result.events[0].light, "lamp");
}

}  // namespace
}  // namespace tilf::tracking
