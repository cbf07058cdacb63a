#pragma once
// Synthetic tracker footage: the tracker camera's view of a scene whose lights follow a
// scripted trajectory (moves, turns, dims, switches), with AprilTag markers mounted on the
// lights. The room is path-traced through render (re-rendered when the lights change); the
// markers, each fixture's brightness patch and the lamp's glow are drawn over it as planar
// objects seen through the same camera, supersampled. A camera model then applies motion
// blur (sub-frame times), over-exposure bloom, the exposure/response, sensor noise and 8-bit
// quantisation. Trajectory format: docs/tracking.md.
#include <tilf/render/camera.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/progress.hpp>
#include <tilf/render/ray.hpp>
#include <tilf/render/scene.hpp>

#include <nlohmann/json_fwd.hpp>

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace tilf::capture {

// One scripted change: from t on, over duration seconds (0: a step), the light moves linearly
// from its state at t to target's fields (direction: normalised lerp; on switches at t).
struct TrajectoryEvent {
  double t = 0.0;
  double duration = 0.0;
  LightChange target;
};

struct Trajectory {
  double fps = 30.0;
  double duration = 1.0;  // seconds of footage
  LightState start;       // applied to the scene before the first frame
  std::vector<TrajectoryEvent> events;

  int frame_count() const;
  double frame_time(int index) const { return index / fps; }
};

// Validated against the scene (unknown lights, overlapping events of one light, events past
// the end, ...): SceneError with field() the JSON path, e.g. "events[2].duration".
Trajectory parse_trajectory(const nlohmann::json& json, const Scene& scene);
Trajectory load_trajectory(const std::filesystem::path& path, const Scene& scene);

// The scene's lights at time t under the trajectory (scene = the base state).
std::vector<Light> lights_at(const Scene& scene, const Trajectory& trajectory, double t);

// A marker mounted on a light. Frames as AprilTag's (x right, y down, z into the tag): the
// light's position and direction are fixed in the marker frame, so the marker moves and turns
// with the light. At the start the marker is turned about the light's direction to face the
// camera as squarely as the mount allows.
struct MarkerMount {
  std::string light;
  int side = 0;                     // cells per row, including the white border
  std::vector<std::uint8_t> cells;  // side × side, row-major from the top-left, 0 or 255
  float size = 0.2f;                // edge of the black square (side - 2 cells), m
  Vec3 light_offset{0.0f};
  Vec3 light_direction{0.0f, 0.0f, 1.0f};
  Vec3 patch_offset{0.0f};    // brightness patch centre, marker frame
  float patch_radius = 0.0f;  // 0: no patch
};

struct FootageSettings {
  int width = 640;
  int height = 480;
  int spp = 2;        // path-traced background
  int max_depth = 3;  // scattering events of the background paths
  // Render the room once (under the first frame's lights) instead of whenever the lights
  // change: much cheaper, for tests where the room's shading does not matter.
  bool static_background = false;
  std::uint64_t seed = 1;
  int supersample = 4;  // per axis, for the drawn objects
  // Camera model: v = 255 · (exposure · L)^(1/gamma) + noise, clipped and rounded.
  double exposure = 1.0;
  double gamma = 1.0;
  double noise = 1.0;         // Gaussian read noise, σ in 8-bit levels
  int blur_samples = 1;       // sub-frame times averaged (1: no motion blur)
  double shutter = 0.5;       // exposure time as a fraction of the frame interval
  double bloom = 0.0;         // fraction of over-exposed energy spread into the halo (0: off)
  double bloom_radius = 6.0;  // halo σ, pixels
  // Radiances of the drawn objects (scene units). Markers are lit evenly (paper under the
  // room's ambient light); the patch and lamp scale with the light's intensity × colour.
  double marker_white = 0.6;
  double marker_black = 0.03;
  double patch_radiance = 0.5;
  double lamp_radiance = 20.0;  // the lamp itself as the camera sees it: over-exposed
  float lamp_radius = 0.04f;    // m
};

// Renders the footage frame by frame (8-bit gray, width × height, tightly packed).
class FootageRenderer {
 public:
  FootageRenderer(Scene scene, const Camera& camera, std::vector<MarkerMount> markers,
                  Trajectory trajectory, const FootageSettings& settings);
  ~FootageRenderer();
  FootageRenderer(const FootageRenderer&) = delete;
  FootageRenderer& operator=(const FootageRenderer&) = delete;

  int frame_count() const;
  int width() const;
  int height() const;
  std::int64_t timestamp_ns(int index) const;
  std::vector<std::uint8_t> render_frame(int index);
  // The ground truth of frame index: every light's state at the frame's mid-exposure time.
  LightState truth(int index) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

struct FootageFiles {
  std::filesystem::path video;       // .mkv
  std::filesystem::path timestamps;  // frame_timestamps.hpp sidecar
  std::filesystem::path truth;       // ground truth per frame
};

// The sidecar paths next to video: clip.mkv → clip.json (timestamps), clip.truth.json.
FootageFiles footage_files(const std::filesystem::path& video);

// codec "ffv1" (lossless) or "h264". Returns the number of frames written; progress, if
// given, expects and counts the frames.
int write_footage(FootageRenderer& renderer, const FootageFiles& files, double fps,
                  const std::string& codec = "ffv1", Progress* progress = nullptr);

// {"format": "tilf-footage-truth", "version": 1, "frames": [{"t_ns", "lights": [...]}]}
// with the DESIGN light-state form per light; read back by tests.
struct FootageTruth {
  std::vector<std::int64_t> t_ns;
  std::vector<LightState> frames;
};
FootageTruth read_footage_truth(const std::filesystem::path& path);

}  // namespace tilf::capture
