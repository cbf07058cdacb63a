#include <gtest/gtest.h>
#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/pose_calibration.hpp>
#include <tilf/tracking/synthetic_targets.hpp>
#include <tilf/tracking/tag_detector.hpp>
#include <tilf/tracking/tag_pose.hpp>

#include <glm/geometric.hpp>
#include <nlohmann/json.hpp>

namespace tilf::tracking {
namespace {

using nlohmann::json;

// The studio's tracker camera (1280x720 scaled to 960x540 for speed), an off-centre principal
// point and a mild distortion; the room's tags about 3 m away.
CameraIntrinsics room_camera() {
  CameraIntrinsics k = intrinsics_from_fov(glm::radians(60.0f), 960, 540);
  k.cx += 6.3;
  k.cy -= 4.1;
  k.distortion = {-0.05, 0.01, 0.0, 0.0, 0.0};
  return k;
}

CameraPose room_camera_pose() {
  return CameraPose::look_at(Vec3(2.8f, 2.7f, -2.3f), Vec3(0.0f, 2.8f, 2.0f), Vec3(0, 1, 0));
}

// Six tags 3 m from the camera spread over its view, each turned 25-35° away from facing it
// (so they do not share a plane), ids 10..15, 20 cm.
RoomTags room_tags(const CameraPose& cam) {
  RoomTags room;
  const double yaw[] = {-18, 0, 18, -18, 0, 18};
  const double pitch[] = {-9, -9, -9, 9, 9, 9};
  for (int i = 0; i < 6; ++i) {
    const double a = glm::radians(yaw[i]), b = glm::radians(pitch[i]);
    const glm::dvec3 ray_cam{std::sin(a) * std::cos(b), std::sin(b), std::cos(a) * std::cos(b)};
    const glm::dvec3 ray = cam.world_from_camera * ray_cam;
    RoomTag t;
    t.id = 10 + i;
    t.size = 0.2;
    t.position = cam.position + 3.0 * ray;
    const double turn = glm::radians(i % 2 == 0 ? 30.0 : -25.0);
    const glm::dvec3 facing = -ray * std::cos(turn) + cam.world_from_camera[0] * std::sin(turn);
    t.world_from_tag = tag_orientation(facing, {0, 1, 0});
    room.tags.push_back(t);
  }
  return room;
}

std::vector<TagSighting> film(const CameraIntrinsics& k, const CameraPose& cam,
                              const std::vector<RoomTag>& placed, int frames) {
  const TagDetector detector;
  std::vector<PlanarTarget> targets;
  for (const RoomTag& t : placed) {
    PlanarTarget p = apriltag_target(detector, t.id, t.size);
    p.origin = t.position;
    p.world_from_target = t.world_from_tag;
    targets.push_back(std::move(p));
  }
  std::vector<TagSighting> out;
  for (int f = 0; f < frames; ++f) {
    SyntheticViewSettings s;
    s.seed = static_cast<std::uint64_t>(f + 1);
    s.supersample = 2;
    const auto pixels = render_targets(k, cam, targets, s);
    for (const TagDetection& d :
         detector.detect(GrayView{k.width, k.height, k.width, pixels.data()}))
      out.push_back({f, d.id, pose_corners(d)});
  }
  return out;
}

TEST(PoseCalibration, TagsAtKnownPlacesGiveTheCameraPoseWithin1cmAndHalfADegreeAt3m) {
  const CameraIntrinsics k = room_camera();
  const CameraPose truth = room_camera_pose();
  const RoomTags room = room_tags(truth);
  // Filmed: the six tags, one more not in the room's list (a light's marker), and tag 15
  // moved 12 cm since it was measured.
  std::vector<RoomTag> placed = room.tags;
  placed[5].position += glm::dvec3(0.12, 0.0, 0.0);
  RoomTag stranger = room.tags[1];
  stranger.id = 3;
  stranger.position += glm::dvec3(0.0, -0.4, 0.0);
  placed.push_back(stranger);
  const std::vector<TagSighting> sightings = film(k, truth, placed, 2);
  ASSERT_GE(sightings.size(), 12u);

  const PoseCalibration cal = calibrate_pose(k, room, sightings);
  const double dpos = glm::length(cal.pose.position - truth.position);
  const double drot =
      glm::degrees(rotation_angle(cal.pose.world_from_camera, truth.world_from_camera));
  std::printf(
      "pose from %d corners: position error %.2f mm (1σ %.2f %.2f %.2f mm), rotation "
      "error %.3f° (1σ %.3f°), RMS %.3f px\n",
      cal.corners_used, 1e3 * dpos, 1e3 * cal.position_sigma.x, 1e3 * cal.position_sigma.y,
      1e3 * cal.position_sigma.z, drot, cal.rotation_sigma_deg, cal.rms_px);
  for (const TagFit& t : cal.tags)
    std::printf("  tag %d: %d sightings, %.3f px%s\n", t.id, t.sightings, t.rms_px,
                t.used ? "" : " (left out)");
  EXPECT_LT(dpos, 0.01);
  EXPECT_LT(drot, 0.5);
  ASSERT_EQ(cal.tags.size(), 6u);
  for (const TagFit& t : cal.tags)
    EXPECT_EQ(t.used, t.id != 15) << "tag " << t.id << ": " << t.rms_px << " px";
  EXPECT_EQ(cal.unknown_ids, std::vector<int>{3});
  // The stated uncertainty is of the size of the error actually made (not 100x off either way).
  const double sigma = glm::length(cal.position_sigma);
  EXPECT_GT(sigma, 1e-5);
  EXPECT_LT(sigma, 0.01);
}

TEST(PoseCalibration, NoKnownTagIsAnErrorListingTheIds) {
  const CameraIntrinsics k = room_camera();
  const CameraPose cam = room_camera_pose();
  RoomTags room = room_tags(cam);
  const std::vector<TagSighting> sightings = {{0, 3, {}}, {0, 4, {}}};
  room.tags.resize(2);
  try {
    calibrate_pose(k, room, sightings);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_STREQ(e.what(), "none of the tags seen (ids 3, 4) is in the room's tags (ids 10, 11)");
  }
  EXPECT_THROW(calibrate_pose(k, room, std::vector<TagSighting>{}), std::runtime_error);
}

TEST(RoomTags, FileFieldsAreCheckedAndNamed) {
  const json good = json::parse(R"({"format": "tilf-room-tags", "version": 1,
    "tags": [{"id": 10, "size": 0.2, "position": [0, 2, 2], "facing": [0, 0, -1]}]})");
  const RoomTags room = parse_room_tags(good);
  ASSERT_EQ(room.tags.size(), 1u);
  // Facing -Z with +Y up: the tag's x (right, as its viewer sees it) is -X, its y (down) -Y.
  const auto c = room.tags[0].corners();
  EXPECT_NEAR(c[0].x, 0.1, 1e-12);  // AprilTag's first corner: bottom left as seen
  EXPECT_NEAR(c[0].y, 1.9, 1e-12);
  const std::pair<std::function<void(json&)>, std::string> bad[] = {
      {[](json& j) { j["tags"][0]["size"] = 0; }, "tags[0].size"},
      {[](json& j) {
         j["tags"][0]["facing"] = {0, 1, 0};
       },
       "tags[0].facing"},
      {[](json& j) {
         j["tags"][0]["orientation"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
       },
       "tags[0].facing"},
      {[](json& j) { j["tags"].push_back(j["tags"][0]); }, "tags[1].id"},
      {[](json& j) { j["tags"][0]["id"] = 600; }, "tags[0].id"},
      {[](json& j) { j["family"] = "tag99h1"; }, "family"},
      {[](json& j) { j["tags"][0]["colour"] = 1; }, "tags[0].colour"}};
  for (const auto& [edit, field] : bad) {
    json j = good;
    edit(j);
    try {
      parse_room_tags(j);
      ADD_FAILURE() << j.dump();
    } catch (const FieldError& e) {
      EXPECT_EQ(e.field(), field) << e.what();
    }
  }
}

}  // namespace
}  // namespace tilf::tracking
