// Tracking config JSON → TrackingConfig (format: docs/tracking.md). Strict like the scene
// loader: unknown keys and out-of-range values are errors at their JSON path, because a typo
// in a calibration silently moves every light the tracker reports.
#include <tilf/capture/camera_response.hpp>
#include <tilf/render/json_reader.hpp>
#include <tilf/tracking/camera_files.hpp>
#include <tilf/tracking/tag_detector.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <glm/matrix.hpp>

#include <algorithm>
#include <fstream>
#include <set>
#include <sstream>

namespace tilf::tracking {
namespace {

using json_reader::fail;
using json_reader::field_index;
using json_reader::json;
using json_reader::JsonObject;
using json_reader::kNonNegative;
using json_reader::kPositive;
using json_reader::Range;

constexpr Range kFraction{0.0, true, 1.0, true};

std::filesystem::path referenced_file(const JsonObject& c, std::string_view key,
                                      const ConfigFiles* files) {
  const std::string name = c.string(key);
  if (files == nullptr)
    fail(c.field(key), "a file reference is allowed only in a config file (inline the values)");
  if (name.empty()) fail(c.field(key), "must name a file");
  const std::filesystem::path p(name);
  return p.is_absolute() ? p : files->folder / p;
}

// Normalised in float, with a 1e-6 floor on the length, as tracking configs always were: the
// scene reader's double normalisation could round a marker's light direction an ulp apart.
Vec3 marker_direction(const JsonObject& m, std::string_view key) {
  const Vec3 v = m.vec3(key);
  const float len = glm::length(v);
  if (!(len > 1e-6f)) fail(m.field(key), "has zero length");
  return v / len;
}

// The intrinsics inline, or from the camera.json that "intrinsics" names (relative to the
// config's folder; only a config read from a file may reference files).
CameraIntrinsics camera_intrinsics(const JsonObject& c, const ConfigFiles* files,
                                   std::vector<ConfigSource>& sources) {
  if (!c.has("intrinsics")) return read_intrinsics(c);
  for (const char* key : {"width", "height", "fx", "fy", "cx", "cy", "distortion"}) {
    if (c.has(key))
      fail(c.field(key), "give either intrinsics (a camera.json) or the inline fields");
  }
  const std::filesystem::path file = referenced_file(c, "intrinsics", files);
  const CameraFile cam = read_camera_file(file);
  if (cam.model != LensModel::Pinhole)
    fail(c.field("intrinsics"), file.string() + " is a " + lens_model_name(cam.model) +
                                    " calibration; the tracker models pinhole lenses only");
  sources.push_back({"camera.intrinsics", file.string()});
  return cam.intrinsics;
}

CameraPose camera_pose(const JsonObject& c, const ConfigFiles* files,
                       std::vector<ConfigSource>& sources) {
  const int given = int{c.has("pose")} + int{c.has("rotation")} + int{c.has("look_at")};
  if (given != 1) fail(c.field("rotation"), "give exactly one of pose, rotation and look_at");
  if (c.has("up") && !c.has("look_at")) fail(c.field("up"), "only goes with look_at");
  if (c.has("pose")) {
    if (c.has("position")) fail(c.field("position"), "comes from the pose file");
    const std::filesystem::path file = referenced_file(c, "pose", files);
    sources.push_back({"camera.pose", file.string()});
    return read_pose_file(file);
  }
  const Vec3 position = c.vec3("position");
  if (c.has("look_at")) {
    const Vec3 target = c.vec3("look_at");
    const Vec3 up = c.vec3_or("up", Vec3(0.0f, 1.0f, 0.0f));
    if (glm::length(target - position) < 1e-6f) fail(c.field("look_at"), "equals position");
    try {
      return CameraPose::look_at(position, target, up);
    } catch (const std::invalid_argument&) {
      fail(c.field("up"), "is parallel to the viewing direction");
    }
  }
  CameraPose pose;
  pose.position = glm::dvec3(position);
  pose.world_from_camera = read_rotation_rows(c.at("rotation"), c.field("rotation"));
  return pose;
}

// The gray response of a camera.response file: Rec. 601 luma of the channels' inverse
// response, as the tracker reads BGR frames as luma (gray_view).
std::vector<double> camera_response(const JsonObject& c, const ConfigFiles* files,
                                    std::vector<ConfigSource>& sources) {
  const std::filesystem::path file = referenced_file(c, "response", files);
  const capture::CameraResponse r = capture::read_camera_response(file);
  if (r.levels() != 256)
    fail(c.field("response"), file.string() + " has " + std::to_string(r.levels()) +
                                  " levels; the tracker reads 8-bit frames (256)");
  std::vector<double> out;
  for (const Rgb& v : r.inverse)
    out.push_back(0.299 * v.r + 0.587 * v.g + 0.114 * v.b);
  sources.push_back({"camera.response", file.string()});
  return out;
}

TrackerCamera read_camera(const JsonObject& c, const ConfigFiles* files,
                          std::vector<ConfigSource>& sources) {
  c.allow({"width", "height", "fx", "fy", "cx", "cy", "distortion", "intrinsics", "position",
           "look_at", "up", "rotation", "pose", "exposure", "gamma", "response", "lock"});
  TrackerCamera cam;
  cam.intrinsics = camera_intrinsics(c, files, sources);
  cam.pose = camera_pose(c, files, sources);
  cam.exposure = c.number_double_or("exposure", 1.0, kPositive);
  cam.gamma = c.number_double_or("gamma", 1.0, kPositive);
  if (c.has("response")) {
    if (c.has("gamma")) fail(c.field("gamma"), "give either gamma or response");
    cam.inverse_response = camera_response(c, files, sources);
  }
  if (c.has("lock")) {
    const JsonObject l = c.object("lock");
    l.allow({"exposure_time", "gain"});
    ExposureLock lock;
    lock.exposure_time = l.number_double("exposure_time", kPositive);
    if (l.has("gain")) lock.gain = l.number_double("gain", kPositive);
    cam.lock = lock;
  }
  return cam;
}

DetectorConfig read_detector(const JsonObject& d) {
  d.allow({"family", "quad_decimate", "quad_sigma", "refine_edges", "max_hamming",
           "min_decision_margin", "threads"});
  DetectorConfig out;
  out.family = d.string_or("family", out.family);
  const auto families = tag_families();
  if (std::find(families.begin(), families.end(), out.family) == families.end()) {
    std::string list;
    for (const auto& f : families)
      list += (list.empty() ? "" : ", ") + f;
    fail(d.field("family"), "unknown tag family '" + out.family + "' (supported: " + list + ")");
  }
  out.quad_decimate = d.number_or("quad_decimate", 1.0f, {1.0, false, 8.0});
  out.quad_sigma = d.number_or("quad_sigma", 0.0f, kNonNegative);
  out.refine_edges = d.boolean_or("refine_edges", true);
  out.max_hamming = d.integer_or("max_hamming", out.max_hamming, {0.0, false, 2.0});
  out.min_decision_margin =
      d.number_or("min_decision_margin", out.min_decision_margin, kNonNegative);
  out.threads = d.integer_or("threads", 1, {1.0, false, 64.0});
  return out;
}

MarkerConfig read_marker(const JsonObject& m, float default_size) {
  m.allow({"id", "light", "size", "light_offset", "light_direction", "brightness",
           "reference_intensity", "reference_brightness"});
  MarkerConfig out;
  out.id = m.integer("id", kNonNegative);
  out.light = m.string("light");
  if (out.light.empty()) fail(m.field("light"), "must name a light");
  out.size = m.number_or("size", default_size, kPositive);
  out.light_offset = m.vec3_or("light_offset", Vec3(0.0f));
  if (m.has("light_direction")) out.light_direction = marker_direction(m, "light_direction");
  if (m.has("brightness")) {
    const JsonObject b = m.object("brightness");
    b.allow({"offset", "radius"});
    out.patch.offset = b.vec3("offset");
    out.patch.radius = b.number("radius", kPositive);
  }
  out.reference_intensity = m.number_or("reference_intensity", 1.0f, kPositive);
  if (m.has("reference_brightness"))
    out.reference_brightness = m.number_double("reference_brightness", kPositive);
  return out;
}

ChangeThresholds read_thresholds(const JsonObject& t) {
  t.allow({"position", "direction_deg", "intensity", "confirm_frames", "settle_frames",
           "settle_fraction", "lost_frames", "off_fraction", "noise_factor"});
  ChangeThresholds out;
  out.position = t.number_or("position", out.position, kPositive);
  out.direction_deg = t.number_or("direction_deg", out.direction_deg, {0.0, true, 180.0});
  out.intensity = t.number_or("intensity", out.intensity, kPositive);
  out.confirm_frames = t.integer_or("confirm_frames", out.confirm_frames, {1.0, false, 100.0});
  out.settle_frames = t.integer_or("settle_frames", out.settle_frames, {1.0, false, 1000.0});
  out.settle_fraction = t.number_or("settle_fraction", out.settle_fraction, kFraction);
  out.lost_frames = t.integer_or("lost_frames", out.lost_frames, {1.0, false, 1000.0});
  out.off_fraction = t.number_or("off_fraction", out.off_fraction, kFraction);
  out.noise_factor = t.number_or("noise_factor", out.noise_factor, kNonNegative);
  return out;
}

PoseConfig read_pose(const JsonObject& p) {
  p.allow({"ambiguity_ratio", "ambiguity_px", "switch_evidence"});
  PoseConfig out;
  out.ambiguity_ratio = p.number_or("ambiguity_ratio", out.ambiguity_ratio, {1.0, false});
  out.ambiguity_px = p.number_or("ambiguity_px", out.ambiguity_px, kNonNegative);
  out.switch_evidence = p.number_or("switch_evidence", out.switch_evidence, kPositive);
  return out;
}

}  // namespace

TagDetectorOptions detector_options(const DetectorConfig& d) {
  TagDetectorOptions o;
  o.family = d.family;
  o.quad_decimate = d.quad_decimate;
  o.quad_sigma = d.quad_sigma;
  o.refine_edges = d.refine_edges;
  o.max_hamming = d.max_hamming;
  o.threads = d.threads;
  return o;
}

const MarkerConfig* TrackingConfig::find_marker(int id) const {
  for (const auto& m : markers) {
    if (m.id == id) return &m;
  }
  return nullptr;
}

TrackingConfig parse_tracking_config(const json& j, const ConfigFiles* files) {
  const JsonObject root(j, "");
  root.allow({"camera", "detector", "marker_size", "markers", "thresholds", "pose", "description"});
  TrackingConfig cfg;
  cfg.camera = read_camera(root.object("camera"), files, cfg.sources);
  if (root.has("detector")) cfg.detector = read_detector(root.object("detector"));
  cfg.marker_size = root.number_or("marker_size", cfg.marker_size, kPositive);
  const json& markers = root.array("markers");
  if (markers.empty()) fail("markers", "must be a non-empty array");
  std::set<int> ids;
  std::set<std::string> lights;
  for (std::size_t i = 0; i < markers.size(); ++i) {
    const std::string f = field_index("markers", i);
    MarkerConfig m = read_marker(JsonObject(markers[i], f), cfg.marker_size);
    if (!ids.insert(m.id).second)
      fail(f + ".id", "marker id " + std::to_string(m.id) + " is listed twice");
    if (!lights.insert(m.light).second)
      fail(f + ".light", "light '" + m.light + "' already has a marker");
    cfg.markers.push_back(std::move(m));
  }
  if (root.has("thresholds")) cfg.thresholds = read_thresholds(root.object("thresholds"));
  if (root.has("pose")) cfg.pose = read_pose(root.object("pose"));
  // Ids outside the family can never be detected: a config error, not a silent miss.
  const TagDetector family(TagDetectorOptions{.family = cfg.detector.family});
  for (std::size_t i = 0; i < cfg.markers.size(); ++i) {
    if (cfg.markers[i].id >= family.family_size()) {
      fail("markers[" + std::to_string(i) + "].id",
           "id " + std::to_string(cfg.markers[i].id) + " is outside " + cfg.detector.family + " (" +
               std::to_string(family.family_size()) + " codes)");
    }
  }
  return cfg;
}

TrackingConfig load_tracking_config(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read tracking config " + path.string());
  std::stringstream text;
  text << in.rdbuf();
  try {
    const ConfigFiles files{path.parent_path()};
    return parse_tracking_config(parse_json(text.str()),
                                 &files);  // a JsonError is a FieldError too
  } catch (const TrackingConfigError& e) {
    throw TrackingConfigError(path.string(), e.field(), e.message());
  }
}

}  // namespace tilf::tracking
