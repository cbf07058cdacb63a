#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/sidecar_json.hpp>
#include <tilf/tracking/camera_files.hpp>

#include <glm/matrix.hpp>

#include <cmath>
#include <fstream>

namespace tilf::tracking {
namespace {

using json_reader::fail;
using json_reader::field_index;
using json_reader::JsonObject;
using json_reader::kPositive;
using nlohmann::json;

constexpr const char* kCameraFormat = "tilf-tracker-camera";
constexpr const char* kPoseFormat = "tilf-tracker-pose";

void write_json(const std::filesystem::path& path, const json& j) {
  capture::write_atomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp, std::ios::binary);
    out << j.dump(2) << "\n";
    if (!out.flush()) throw std::runtime_error("cannot write " + tmp.string());
  });
}

}  // namespace

CameraIntrinsics read_intrinsics(const JsonObject& c) {
  CameraIntrinsics k;
  k.width = c.integer("width", kPositive);
  k.height = c.integer("height", kPositive);
  k.fx = c.number_double("fx", kPositive);
  k.fy = c.number_double("fy", kPositive);
  k.cx = c.number_double("cx", {-0.5, false, k.width - 0.5, false});
  k.cy = c.number_double("cy", {-0.5, false, k.height - 0.5, false});
  if (c.has("distortion")) {
    const json& d = c.array("distortion");
    const std::string f = c.field("distortion");
    if (d.size() > 5) fail(f, "must be an array of up to 5 numbers (k1, k2, p1, p2, k3)");
    for (std::size_t i = 0; i < d.size(); ++i)
      k.distortion[i] = json_reader::read_double(d[i], field_index(f, i));
  }
  return k;
}

glm::dmat3 read_rotation_rows(const json& r, const std::string& f) {
  json_reader::read_array(r, f);
  if (r.size() != 3) fail(f, "must be 3 rows of 3 numbers");
  glm::dmat3 m{1.0};
  for (int i = 0; i < 3; ++i) {
    const json& row = json_reader::read_array(r[i], field_index(f, static_cast<std::size_t>(i)));
    if (row.size() != 3) fail(field_index(f, static_cast<std::size_t>(i)), "must be 3 numbers");
    for (int j = 0; j < 3; ++j) {
      m[j][i] = json_reader::read_double(
          row[j],
          field_index(field_index(f, static_cast<std::size_t>(i)), static_cast<std::size_t>(j)));
    }
  }
  const glm::dmat3 should_be_identity = glm::transpose(m) * m;
  for (int i = 0; i < 3; ++i) {
    for (int j = 0; j < 3; ++j) {
      if (std::abs(should_be_identity[i][j] - (i == j ? 1.0 : 0.0)) > 1e-3)
        fail(f, "is not a rotation (rows must be orthonormal)");
    }
  }
  if (glm::determinant(m) < 0.0) fail(f, "is a reflection (determinant -1)");
  return m;
}

json rotation_rows_json(const glm::dmat3& m) {
  json rows = json::array();
  for (int i = 0; i < 3; ++i)
    rows.push_back({m[0][i], m[1][i], m[2][i]});
  return rows;
}

void write_camera_file(const std::filesystem::path& path, const IntrinsicsCalibration& cal,
                       const json& report) {
  const CameraIntrinsics& k = cal.intrinsics;
  json j = {{"format", kCameraFormat},
            {"version", 1},
            {"model", lens_model_name(cal.model)},
            {"width", k.width},
            {"height", k.height},
            {"fx", k.fx},
            {"fy", k.fy},
            {"cx", k.cx},
            {"cy", k.cy}};
  j["distortion"] = cal.model == LensModel::Fisheye
                        ? json{k.distortion[0], k.distortion[1], k.distortion[2], k.distortion[3]}
                        : json(k.distortion);
  j["calibration"] = report;
  write_json(path, j);
}

CameraFile read_camera_file(const std::filesystem::path& path) {
  const json j = capture::detail::read_sidecar_json(path, "camera calibration");
  return capture::detail::naming_file(path, [&] {
    const JsonObject root(j, "");
    root.allow({"format", "version", "model", "width", "height", "fx", "fy", "cx", "cy",
                "distortion", "calibration"});
    capture::detail::check_sidecar_format(root, kCameraFormat, 1);
    CameraFile out;
    try {
      out.model = parse_lens_model(root.string_or("model", "pinhole"));
    } catch (const std::invalid_argument&) {
      fail("model", "must be \"pinhole\" or \"fisheye\"");
    }
    out.intrinsics = read_intrinsics(root);
    if (out.model == LensModel::Fisheye && root.array("distortion").size() != 4)
      fail("distortion", "a fisheye lens has 4 coefficients (k1..k4)");
    return out;
  });
}

void write_pose_file(const std::filesystem::path& path, const CameraPose& pose,
                     const json& report) {
  const glm::dvec3& p = pose.position;
  json j = {{"format", kPoseFormat},
            {"version", 1},
            {"position", {p.x, p.y, p.z}},
            {"rotation", rotation_rows_json(pose.world_from_camera)}};
  j["fit"] = report;
  write_json(path, j);
}

CameraPose read_pose_file(const std::filesystem::path& path) {
  const json j = capture::detail::read_sidecar_json(path, "camera pose");
  return capture::detail::naming_file(path, [&] {
    const JsonObject root(j, "");
    root.allow({"format", "version", "position", "rotation", "fit"});
    capture::detail::check_sidecar_format(root, kPoseFormat, 1);
    CameraPose pose;
    const json& pos = root.array("position");
    if (pos.size() != 3) fail("position", "must be 3 numbers");
    for (std::size_t i = 0; i < 3; ++i)
      pose.position[static_cast<int>(i)] =
          json_reader::read_double(pos[i], field_index("position", i));
    pose.world_from_camera = read_rotation_rows(root.at("rotation"), "rotation");
    return pose;
  });
}

}  // namespace tilf::tracking
