#pragma once
// The tracker camera's calibration files, written by `tilf calibrate` and referenced from a
// tracking config's camera block (docs/tracking.md, "Calibration"):
//   camera.json {"format": "tilf-tracker-camera", "version": 1, "model": "pinhole",
//                "width", "height", "fx", "fy", "cx", "cy", "distortion": [k1, k2, p1, p2, k3],
//                "calibration": {...the report...}}
//   pose.json   {"format": "tilf-tracker-pose", "version": 1, "position": [x, y, z],
//                "rotation": [3 rows of world_from_camera], "fit": {...the report...}}
// The intrinsics and pose fields are the ones a camera block holds inline, read by the same
// functions. Errors name the file and the field.
#include <tilf/render/json_reader.hpp>
#include <tilf/tracking/camera_model.hpp>
#include <tilf/tracking/intrinsics_calibration.hpp>

#include <nlohmann/json.hpp>

#include <filesystem>

namespace tilf::tracking {

// width, height, fx, fy, cx, cy, distortion of an object (a camera block or camera.json).
CameraIntrinsics read_intrinsics(const json_reader::JsonObject& o);
// 3 rows of 3 numbers forming a rotation (orthonormal within 1e-3, determinant +1).
glm::dmat3 read_rotation_rows(const nlohmann::json& rows, const std::string& field);
nlohmann::json rotation_rows_json(const glm::dmat3& m);

struct CameraFile {
  CameraIntrinsics intrinsics;
  LensModel model = LensModel::Pinhole;
};

// report: the calibration's details, stored under "calibration" for the reader of the file.
void write_camera_file(const std::filesystem::path& path, const IntrinsicsCalibration& cal,
                       const nlohmann::json& report);
CameraFile read_camera_file(const std::filesystem::path& path);

void write_pose_file(const std::filesystem::path& path, const CameraPose& pose,
                     const nlohmann::json& report);
CameraPose read_pose_file(const std::filesystem::path& path);

}  // namespace tilf::tracking
