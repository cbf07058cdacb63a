#pragma once
// The tracking config (format: docs/tracking.md): the tracker camera (intrinsics, distortion,
// pose in the scene frame, exposure), the detector, the markers (id → light, the marker →
// light transform, the brightness patch) and the change thresholds. Validation is strict;
// every error is a TrackingConfigError whose field() is the JSON path.
#include <tilf/render/field_error.hpp>
#include <tilf/tracking/camera_model.hpp>

#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tilf::tracking {

// Config errors name the JSON path of the offending field (FieldError, field_error.hpp).
using TrackingConfigError = FieldError;

// Exposure model: a frame pixel v (0..255) reads radiance L through
//   v = 255 · (exposure · L)^(1/gamma), clipped,
// so L = (v/255)^gamma / exposure. Brightness is compared in these units, which makes an
// exposure change between frames cancel out (DESIGN.md §7, tracking config).
// A live camera's exposure fixed for tracking (v4l2://, libcamera://): auto exposure off,
// this exposure time and gain, so that the camera's own adjustments cannot read as dimming.
struct ExposureLock {
  double exposure_time = 0.0;  // s
  std::optional<double> gain;  // the camera's units; unset: left as it is
};

struct TrackerCamera {
  CameraIntrinsics intrinsics;
  CameraPose pose;
  double exposure = 1.0;  // of the frames, relative units (e.g. ms); > 0
  double gamma = 1.0;     // sensor response exponent; 1 = linear
  // From camera.response (a tilf-camera-response file): pixel level → relative exposure,
  // 256 entries, replacing the gamma curve. Empty: the gamma curve.
  std::vector<double> inverse_response;
  std::optional<ExposureLock> lock;  // camera.lock
};

struct TagDetectorOptions;  // tag_detector.hpp

struct DetectorConfig {
  std::string family = "tag36h11";
  float quad_decimate = 1.0f;
  float quad_sigma = 0.0f;
  bool refine_edges = true;
  int max_hamming = 1;
  float min_decision_margin = 20.0f;  // detections below this are dropped (gating)
  int threads = 1;
};

// A disc on the light fixture, coplanar with the marker, that glows with the lamp (a
// diffuser window). Its radiance is proportional to the lamp's emission and, being a
// radiance, independent of distance and viewing angle: the tracker's intensity measure.
struct BrightnessPatch {
  Vec3 offset{0.0f};  // centre in the marker frame (m)
  float radius = 0.04f;
};

struct MarkerConfig {
  int id = 0;
  std::string light;
  float size = 0.0f;  // edge of the black square (m); the config's marker_size unless given
  // Marker → light: the light's position and direction in the marker frame (AprilTag's:
  // x right, y down, z into the tag).
  Vec3 light_offset{0.0f};
  Vec3 light_direction{0.0f, 0.0f, 1.0f};
  BrightnessPatch patch;
  float reference_intensity = 1.0f;  // the light's intensity when the reference is taken
  // Patch radiance at reference_intensity (units of the exposure model). Unset: taken from
  // the first frame that sees the marker with the light on.
  std::optional<double> reference_brightness;
};

struct ChangeThresholds {
  float position = 0.02f;         // m
  float direction_deg = 3.0f;     // degrees
  float intensity = 0.05f;        // relative to the emitted intensity
  int confirm_frames = 2;         // consecutive frames beyond a threshold before emitting
  int settle_frames = 5;          // still frames after which a refined state is emitted once
  float settle_fraction = 0.25f;  // refine when the still mean is this far (× threshold) off
  int lost_frames = 3;            // missed frames before a marker is reported lost
  float off_fraction = 0.1f;      // brightness below this × reference: the light is off
  float noise_factor = 3.0f;      // thresholds rise to this × a marker's measured noise
};

struct PoseConfig {
  // Two pose solutions whose reprojection errors differ by less than this factor (plus
  // ambiguity_px) are ambiguous; temporal consistency decides between them.
  float ambiguity_ratio = 1.5f;
  float ambiguity_px = 0.1f;
  // Accumulated evidence (px²) for the other solution that flips a marker's pose track.
  float switch_evidence = 0.5f;
};

// A part of the config that came from a calibration file rather than from the config itself
// (camera.intrinsics: camera.json, camera.pose: pose.json), for `tilf track` to report.
struct ConfigSource {
  std::string part;  // "camera.intrinsics", "camera.pose", "camera.response"
  std::string file;
};

// Where the files a config references are resolved: relative to its folder.
struct ConfigFiles {
  std::filesystem::path folder;
};

struct TrackingConfig {
  TrackerCamera camera;
  DetectorConfig detector;
  float marker_size = 0.2f;
  std::vector<MarkerConfig> markers;
  ChangeThresholds thresholds;
  PoseConfig pose;
  std::vector<ConfigSource> sources;  // empty: every number typed in the config

  const MarkerConfig* find_marker(int id) const;
};

// files: where references to calibration files resolve; nullptr (a config from the network)
// refuses them, so that a request cannot make the service read local files.
// The detector options of a config's detector block (the gate is the caller's).
TagDetectorOptions detector_options(const DetectorConfig& detector);

TrackingConfig parse_tracking_config(const nlohmann::json& json,
                                     const ConfigFiles* files = nullptr);
TrackingConfig load_tracking_config(const std::filesystem::path& path);

}  // namespace tilf::tracking
