#include <gtest/gtest.h>
#include <tilf/tracking/camera_files.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <glm/matrix.hpp>
#include <nlohmann/json.hpp>

#include <filesystem>
#include <fstream>

namespace tilf::tracking {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

fs::path fresh_dir(const std::string& name) {
  const fs::path dir = fs::path(testing::TempDir()) / name;
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

IntrinsicsCalibration a_calibration() {
  IntrinsicsCalibration cal;
  cal.intrinsics = {800, 600, 701.5, 702.25, 401.0, 298.5, {-0.1, 0.02, 0.001, -0.002, 0.003}};
  return cal;
}

CameraPose a_pose() {
  return CameraPose::look_at(Vec3(2.8f, 2.7f, -2.3f), Vec3(0.0f, 2.8f, 2.0f), Vec3(0, 1, 0));
}

json config_with(const json& camera) {
  return {{"camera", camera}, {"markers", json::array({{{"id", 1}, {"light", "spot"}}})}};
}

void write(const fs::path& p, const json& j) {
  std::ofstream(p) << j.dump();
}

TEST(CameraFiles, TrackingConfigTakesTheCameraFromCalibrationFilesAndSaysSo) {
  const fs::path dir = fresh_dir("camera_files_refs");
  write_camera_file(dir / "camera.json", a_calibration(), {{"rms_px", 0.2}});
  write_pose_file(dir / "pose.json", a_pose(), {{"rms_px", 0.3}});
  write(dir / "tracking.json",
        config_with({{"intrinsics", "camera.json"}, {"pose", "pose.json"}, {"exposure", 2.0}}));
  const TrackingConfig cfg = load_tracking_config(dir / "tracking.json");
  const CameraIntrinsics& k = cfg.camera.intrinsics;
  EXPECT_EQ(k.width, 800);
  EXPECT_DOUBLE_EQ(k.fy, 702.25);
  EXPECT_DOUBLE_EQ(k.distortion[4], 0.003);
  EXPECT_LT(glm::length(cfg.camera.pose.position - a_pose().position), 1e-12);
  EXPECT_NEAR(glm::determinant(cfg.camera.pose.world_from_camera), 1.0, 1e-9);
  EXPECT_NEAR(cfg.camera.pose.world_from_camera[2].z, a_pose().world_from_camera[2].z, 1e-12);
  ASSERT_EQ(cfg.sources.size(), 2u);
  EXPECT_EQ(cfg.sources[0].part, "camera.intrinsics");
  EXPECT_EQ(cfg.sources[0].file, (dir / "camera.json").string());
  EXPECT_EQ(cfg.sources[1].part, "camera.pose");
}

TEST(CameraFiles, BadReferencesAreNamed) {
  const fs::path dir = fresh_dir("camera_files_bad");
  write_camera_file(dir / "camera.json", a_calibration(), json::object());
  IntrinsicsCalibration fish = a_calibration();
  fish.model = LensModel::Fisheye;
  write_camera_file(dir / "fisheye.json", fish, json::object());
  const auto fails = [&](const json& camera, const std::string& field, const std::string& what) {
    write(dir / "tracking.json", config_with(camera));
    try {
      load_tracking_config(dir / "tracking.json");
      ADD_FAILURE() << camera.dump() << " accepted";
    } catch (const TrackingConfigError& e) {
      EXPECT_EQ(e.field(), field) << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(field, "") << e.what();
      EXPECT_NE(std::string(e.what()).find(what), std::string::npos) << e.what();
    }
  };
  const json look = {{"position", {0, 1, 0}}, {"look_at", {0, 1, 1}}};
  json both = look;
  both["intrinsics"] = "camera.json";
  both["fx"] = 500;
  fails(both, "camera.fx", "either intrinsics");
  json fisheye = look;
  fisheye["intrinsics"] = "fisheye.json";
  fails(fisheye, "camera.intrinsics", "pinhole lenses only");
  json missing = look;
  missing["intrinsics"] = "nope.json";
  fails(missing, "", "nope.json: cannot open the camera calibration");
  json two_poses = look;
  two_poses["intrinsics"] = "camera.json";
  two_poses["pose"] = "pose.json";
  fails(two_poses, "camera.rotation", "exactly one of pose, rotation and look_at");
  // A config from the network (no folder) may not make the service read files.
  json inline_ref = config_with(look);
  inline_ref["camera"]["intrinsics"] = "camera.json";
  try {
    parse_tracking_config(inline_ref);
    ADD_FAILURE() << "file reference accepted without a folder";
  } catch (const TrackingConfigError& e) {
    EXPECT_EQ(e.field(), "camera.intrinsics");
  }
}

TEST(CameraFiles, CameraFileErrorsNameTheFileAndField) {
  const fs::path dir = fresh_dir("camera_files_fields");
  write_camera_file(dir / "camera.json", a_calibration(), json::object());
  std::ifstream in(dir / "camera.json");
  const json good = json::parse(in);
  const auto fails = [&](json j, const std::string& what) {
    write(dir / "edited.json", j);
    try {
      read_camera_file(dir / "edited.json");
      ADD_FAILURE() << j.dump() << " accepted";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find("edited.json: " + what), std::string::npos) << e.what();
    }
  };
  json j = good;
  j["fx"] = -1;
  fails(j, "fx: must be > 0");
  j = good;
  j["format"] = "tilf-tracker-pose";
  fails(j, "format");
  j = good;
  j.erase("cy");
  fails(j, "cy");
  j = good;
  j["model"] = "orthographic";
  fails(j, "model");
  // And the pose file.
  write_pose_file(dir / "pose.json", a_pose(), json::object());
  std::ifstream pin(dir / "pose.json");
  json pose = json::parse(pin);
  pose["rotation"][1] = {0, 0, 0};
  write(dir / "edited.json", pose);
  EXPECT_THROW(
      {
        try {
          read_pose_file(dir / "edited.json");
        } catch (const std::runtime_error& e) {
          EXPECT_NE(std::string(e.what()).find("edited.json: rotation: is not a rotation"),
                    std::string::npos)
              << e.what();
          throw;
        }
      },
      std::runtime_error);
}

}  // namespace
}  // namespace tilf::tracking
