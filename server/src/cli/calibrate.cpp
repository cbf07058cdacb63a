// `tilf calibrate intrinsics|pose|response|synth`: the tracker camera's numbers measured, not
// typed (docs/tracking.md, "Calibration"): its intrinsics from views of a chessboard, its pose
// from AprilTags at known places in the room, its response from frames at known exposure
// times, and synthetic calibration clips rendered through a scene's camera.
#include <spdlog/spdlog.h>
#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/exposure_lock.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/probe_session.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/tracking/calibration_frames.hpp>
#include <tilf/tracking/camera_files.hpp>
#include <tilf/tracking/intrinsics_calibration.hpp>
#include <tilf/tracking/light_offsets.hpp>
#include <tilf/tracking/pose_calibration.hpp>
#include <tilf/tracking/synthetic_targets.hpp>
#include <tilf/tracking/tag_detector.hpp>

#include <filesystem>
#include <fstream>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// ---- intrinsics ----

struct IntrinsicsCli {
  std::string source, board, out, model = "pinhole";
  std::vector<std::string> images;
  tracking::BoardCollectOptions collect;
  tracking::IntrinsicsOptions fit;
};

tracking::BoardCollection collect(const IntrinsicsCli& o, const tracking::BoardSpec& board) {
  if (o.source.empty() == o.images.empty())
    throw std::invalid_argument("--source: give exactly one of --source and --images");
  if (!o.images.empty()) {
    const std::vector<fs::path> files(o.images.begin(), o.images.end());
    return tracking::collect_board_views(files, board, o.collect);
  }
  const auto source = capture::open_frame_source(o.source);
  return tracking::collect_board_views(*source, board, o.collect);
}

json intrinsics_report(const tracking::IntrinsicsCalibration& cal,
                       const tracking::BoardCollection& c, const std::string& board,
                       const std::string& from) {
  json views = json::array();
  for (const auto& v : cal.views)
    views.push_back({{"frame", v.frame}, {"rms_px", v.rms}, {"rejected", v.rejected}});
  return {{"board", board},
          {"source", from},
          {"frames", c.frames},
          {"frames_with_board", c.frames_with_board},
          {"views_used", cal.views_used},
          {"rms_px", cal.rms},
          {"views", views}};
}

void run_intrinsics(IntrinsicsCli o) {
  const tracking::BoardSpec board = tracking::parse_board_spec(o.board);
  o.fit.model = tracking::parse_lens_model(o.model);
  const tracking::BoardCollection c = collect(o, board);
  spdlog::info("{} frames read, the board in {}, {} views kept", c.frames, c.frames_with_board,
               c.views.size());
  const tracking::IntrinsicsCalibration cal =
      tracking::calibrate_intrinsics(board, c.views, c.width, c.height, o.fit);
  for (const auto& v : cal.views)
    spdlog::info("  frame {:4}: {:.3f} px{}", v.frame, v.rms, v.rejected ? "  (rejected)" : "");
  const auto& k = cal.intrinsics;
  spdlog::info("{} {}x{}: fx {:.2f} fy {:.2f} cx {:.2f} cy {:.2f}, RMS {:.3f} px over {} views",
               tracking::lens_model_name(cal.model), k.width, k.height, k.fx, k.fy, k.cx, k.cy,
               cal.rms, cal.views_used);
  const std::string from =
      o.images.empty() ? o.source : std::to_string(o.images.size()) + " images";
  tracking::write_camera_file(o.out, cal, intrinsics_report(cal, c, o.board, from));
  spdlog::info("wrote {}", o.out);
}

void add_intrinsics(CLI::App* calibrate) {
  auto o = std::make_shared<IntrinsicsCli>();
  auto* cmd = calibrate->add_subcommand(
      "intrinsics", "Focal lengths, principal point and distortion from views of a chessboard");
  cmd->add_option("--source", o->source, "Frame source: replay://DIR, v4l2://..., libcamera://...");
  cmd->add_option("--images", o->images, "Or still photographs A.jpg,B.png,...")->delimiter(',');
  cmd->add_option("--board", o->board, "chessboard:COLSxROWS:SQUARE (inner corners, metres)")
      ->required();
  cmd->add_option("--out", o->out, "camera.json to write")->required();
  cmd->add_option("--model", o->model, "pinhole (Brown-Conrady distortion) or fisheye")
      ->capture_default_str();
  cmd->add_flag("--fix-aspect-ratio", o->fit.fix_aspect_ratio, "Fit fx = fy (square pixels)");
  cmd->add_option("--outlier-factor", o->fit.outlier_factor,
                  "Reject views whose RMS exceeds this x the median (0: keep all)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--min-views", o->fit.min_views, "Fewer usable views is an error")
      ->capture_default_str()
      ->check(CLI::Range(3, 1000));
  cmd->add_option("--max-views", o->collect.max_views, "Stop reading once this many are kept")
      ->capture_default_str()
      ->check(CLI::Range(3, 1000));
  cmd->add_option("--max-frames", o->collect.max_frames, "Frames read at most (0: all)")
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--min-motion", o->collect.min_motion,
                  "A view is kept when its corners moved this x the image diagonal")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  cmd->add_option("--refine-window", o->collect.refine_half_window,
                  "cornerSubPix half window, px (0: from the corner spacing)")
      ->check(CLI::Range(0, 50));
  cmd->callback([o] { run_intrinsics(*o); });
}

// ---- pose ----

struct PoseCli {
  std::string source, camera, tags, out;
  std::int64_t max_frames = 30;
  tracking::DetectorConfig detector;
  tracking::PoseCalibrationOptions fit;
};

json pose_report(const tracking::PoseCalibration& cal, const PoseCli& o, std::int64_t frames) {
  json tags = json::array();
  for (const auto& t : cal.tags) {
    tags.push_back(
        {{"id", t.id}, {"sightings", t.sightings}, {"rms_px", t.rms_px}, {"used", t.used}});
  }
  const glm::dvec3& s = cal.position_sigma;
  return {{"source", o.source},
          {"camera", o.camera},
          {"tags_file", o.tags},
          {"frames", frames},
          {"corners_used", cal.corners_used},
          {"rms_px", cal.rms_px},
          {"position_sigma_m", {s.x, s.y, s.z}},
          {"rotation_sigma_deg", cal.rotation_sigma_deg},
          {"tags", tags},
          {"unknown_tags", cal.unknown_ids}};
}

void run_pose(const PoseCli& o) {
  const tracking::CameraFile cam = tracking::read_camera_file(o.camera);
  if (cam.model != tracking::LensModel::Pinhole)
    throw std::invalid_argument("--camera: " + o.camera +
                                " is a fisheye calibration; the pose "
                                "is solved for pinhole lenses only");
  const tracking::RoomTags room = tracking::load_room_tags(o.tags);
  const auto source = capture::open_frame_source(o.source);
  const tracking::TagCollection seen =
      tracking::collect_tag_sightings(*source, room.family, o.detector, o.max_frames);
  const tracking::CameraIntrinsics k = cam.intrinsics.scaled_to(seen.width, seen.height);
  const tracking::PoseCalibration cal = tracking::calibrate_pose(k, room, seen.sightings, o.fit);
  for (const auto& t : cal.tags) {
    spdlog::info("  tag {:3}: {} sightings, {:.3f} px{}", t.id, t.sightings, t.rms_px,
                 t.used ? "" : "  (left out: disagrees with the others; moved?)");
  }
  for (int id : cal.unknown_ids)
    spdlog::warn("tag {} is not in {}: ignored", id, o.tags);
  const glm::dvec3& p = cal.pose.position;
  const glm::dvec3& s = cal.position_sigma;
  spdlog::info(
      "camera at ({:.4f}, {:.4f}, {:.4f}) m ± ({:.1f}, {:.1f}, {:.1f}) mm, rotation ± "
      "{:.3f}°, RMS {:.3f} px over {} corners of {} frames",
      p.x, p.y, p.z, 1e3 * s.x, 1e3 * s.y, 1e3 * s.z, cal.rotation_sigma_deg, cal.rms_px,
      cal.corners_used, seen.frames);
  tracking::write_pose_file(o.out, cal.pose, pose_report(cal, o, seen.frames));
  spdlog::info("wrote {}", o.out);
}

void add_pose(CLI::App* calibrate) {
  auto o = std::make_shared<PoseCli>();
  auto* cmd = calibrate->add_subcommand(
      "pose", "The camera's position and orientation in the room from AprilTags at known places");
  cmd->add_option("--source", o->source, "Frame source of the still camera")->required();
  cmd->add_option("--camera", o->camera, "camera.json (tilf calibrate intrinsics)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--tags", o->tags, "tags.json: the room's tags (docs/tracking.md)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--out", o->out, "pose.json to write")->required();
  cmd->add_option("--max-frames", o->max_frames, "Frames read at most (0: all)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--min-decision-margin", o->detector.min_decision_margin,
                  "Detections below it are ignored")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  cmd->add_option("--tag-px", o->fit.tag_px, "A tag this far off the pose (RMS px) is left out")
      ->capture_default_str()
      ->check(CLI::PositiveNumber);
  cmd->callback([o] { run_pose(*o); });
}

// ---- response ----

struct ResponseCli {
  std::string source, method = "debevec", out;
  std::vector<std::string> times;
  std::optional<double> gain;
  std::int64_t max_frames = 64;
};

// A live camera's bracket, its exposure set frame by frame (capture's probe bracket), and the
// camera set back as it was.
std::vector<capture::Frame> controlled_bracket(capture::FrameSource& source,
                                               capture::ExposureControl& control,
                                               const ResponseCli& o) {
  if (o.times.size() < 2)
    throw std::invalid_argument(
        "--exposure-times: a live camera needs two or more, e.g. "
        "1/500,1/250,1/125,1/60");
  std::vector<double> times;
  for (std::size_t i = 0; i < o.times.size(); ++i)
    times.push_back(
        capture::parse_exposure_time(o.times[i], "--exposure-times[" + std::to_string(i) + "]"));
  std::vector<capture::Frame> frames;
  try {
    frames = capture::take_controlled_bracket(source, control, times, o.gain);
  } catch (...) {
    control.restore();
    throw;
  }
  const std::string failed = control.restore();
  if (!failed.empty()) spdlog::warn("{}: not set back: {}", control.device(), failed);
  return frames;
}

// A recorded bracket: every frame carries its exposure time (replay:// exposure_s).
std::vector<capture::Frame> recorded_bracket(capture::FrameSource& source, const ResponseCli& o) {
  if (!o.times.empty())
    throw std::invalid_argument("--exposure-times: " + o.source +
                                " cannot set its exposure; its frames carry their own times");
  std::vector<capture::Frame> frames;
  while (static_cast<std::int64_t>(frames.size()) < o.max_frames) {
    std::optional<capture::Frame> f = source.next();
    if (!f) break;
    if (!(f->exposure_time > 0.0))
      throw std::runtime_error(o.source + ": frame " + std::to_string(f->sequence) +
                               " carries no exposure time (a replay needs exposure_s in its "
                               "timestamp sidecar)");
    frames.push_back(std::move(*f));
  }
  return frames;
}

void run_response(const ResponseCli& o) {
  const auto source = capture::open_frame_source(o.source);
  capture::ExposureControl* control = source->exposure_control();
  const std::vector<capture::Frame> frames =
      control != nullptr ? controlled_bracket(*source, *control, o) : recorded_bracket(*source, o);
  std::vector<double> times;
  for (const capture::Frame& f : frames) {
    times.push_back(f.exposure_time);
    spdlog::info("  frame {}: exposure {:.6g} s (as the camera reports it)", f.sequence,
                 f.exposure_time);
  }
  const capture::CameraResponse r =
      capture::calibrate_response(frames, times, capture::parse_response_method(o.method));
  capture::write_camera_response(o.out, r);
  spdlog::info(
      "response ({}, {} levels) from {} frames -> {}; exposure estimates agree within "
      "{:.2f} % (median), {:.2f} % (95th percentile); curve {}",
      r.method, r.levels(), frames.size(), o.out, 100.0 * r.fit.median_spread,
      100.0 * r.fit.p95_spread, r.fit.monotonic ? "monotonic" : "NOT monotonic");
}

void add_response(CLI::App* calibrate) {
  auto o = std::make_shared<ResponseCli>();
  auto* cmd = calibrate->add_subcommand(
      "response",
      "The tracker camera's response from frames at known exposure times (the "
      "method of tilf probe response), for camera.response");
  cmd->add_option("--source", o->source,
                  "A live camera (its exposure set in turn) or a replay whose sidecar has "
                  "exposure_s")
      ->required();
  cmd->add_option("--exposure-times", o->times, "Live camera: 1/500,1/250,... (s)")->delimiter(',');
  cmd->add_option("--gain", o->gain, "Live camera: gain held through the bracket");
  cmd->add_option("--method", o->method, "debevec|robertson")->capture_default_str();
  cmd->add_option("--max-frames", o->max_frames, "Replay: frames read at most")
      ->capture_default_str()
      ->check(CLI::Range(2, 1000));
  cmd->add_option("--out", o->out, "Response JSON (tilf-camera-response)")->required();
  cmd->callback([o] { run_response(*o); });
}

// ---- lights ----

struct LightsCli {
  std::string source, config, scene, out;
  std::int64_t max_frames = 30;
};

void run_lights(const LightsCli& o) {
  const tracking::TrackingConfig config = tracking::load_tracking_config(o.config);
  const Scene scene = load_scene(o.scene);
  const auto source = capture::open_frame_source(o.source);
  std::vector<capture::Frame> frames;
  while (static_cast<std::int64_t>(frames.size()) < o.max_frames) {
    std::optional<capture::Frame> f = source->next();
    if (!f) break;
    frames.push_back(std::move(*f));
  }
  if (frames.empty()) throw std::runtime_error(o.source + ": no frames");
  const auto measured = tracking::measure_light_offsets(config, frames, scene.lights);
  json doc = read_json_file(o.config);
  for (std::size_t i = 0; i < measured.size(); ++i) {
    const tracking::MeasuredOffset& m = measured[i];
    json& marker = doc.at("markers").at(i);
    marker["light_offset"] = {m.light_offset.x, m.light_offset.y, m.light_offset.z};
    marker["light_direction"] = {m.light_direction.x, m.light_direction.y, m.light_direction.z};
    spdlog::info(
        "marker {} ({}): light_offset [{:.4f}, {:.4f}, {:.4f}], light_direction [{:.4f}, "
        "{:.4f}, {:.4f}] from {} frames, {:.3f} px, ambiguity {:.2f}",
        m.id, m.light, m.light_offset.x, m.light_offset.y, m.light_offset.z, m.light_direction.x,
        m.light_direction.y, m.light_direction.z, m.frames, m.rms_px, m.ambiguity);
    if (m.ambiguity < 1.5)
      spdlog::warn(
          "marker {}: its two pose solutions fit almost equally well; turn it further "
          "from facing the camera or bring it closer, and measure again",
          m.id);
  }
  capture::write_atomically(o.out, [&](const fs::path& tmp) {
    std::ofstream f(tmp);
    f << doc.dump(2) << "\n";
    if (!f.flush()) throw std::runtime_error("cannot write " + tmp.string());
  });
  spdlog::info("wrote {} (the config with the measured offsets)", o.out);
}

void add_lights(CLI::App* calibrate) {
  auto o = std::make_shared<LightsCli>();
  auto* cmd = calibrate->add_subcommand(
      "lights",
      "Each marker's light offset and direction, with the lamps where the scene has "
      "them");
  cmd->add_option("--source", o->source, "Frame source of the tracker camera")->required();
  cmd->add_option("--config", o->config, "Tracking config (its camera calibrated)")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--scene", o->scene, "Scene JSON: the lights' poses")
      ->required()
      ->check(CLI::ExistingFile);
  cmd->add_option("--max-frames", o->max_frames, "Frames read at most")
      ->capture_default_str()
      ->check(CLI::Range(1, 10000));
  cmd->add_option("--out", o->out, "The config with the measured offsets")->required();
  cmd->callback([o] { run_lights(*o); });
}

// ---- synth ----

struct SynthCli {
  std::string scene, camera = "tracker", res = "1280x720", board, tags, out;
  double noise = 1.0;
  int supersample = 2;
  int frames = 3;  // of the tags
};

// The board before the camera in the poses of a calibration clip.
std::vector<std::vector<std::uint8_t>> board_clip(const SynthCli& o,
                                                  const tracking::CameraIntrinsics& k) {
  const tracking::BoardSpec board = tracking::parse_board_spec(o.board);
  tracking::PlanarTarget target = tracking::chessboard_target(board);
  target.origin = -tracking::board_origin_offset(board);
  std::vector<std::vector<std::uint8_t>> frames;
  for (const tracking::CameraPose& pose : tracking::calibration_board_poses(board, k)) {
    tracking::SyntheticViewSettings s;
    s.noise = o.noise;
    s.supersample = o.supersample;
    s.seed = frames.size() + 1;
    frames.push_back(tracking::render_targets(k, pose, {&target, 1}, s));
  }
  return frames;
}

// The room's tags seen from the camera's place (frames differ only in their noise).
std::vector<std::vector<std::uint8_t>> tags_clip(const SynthCli& o,
                                                 const tracking::CameraIntrinsics& k,
                                                 const tracking::CameraPose& pose) {
  const tracking::RoomTags room = tracking::load_room_tags(o.tags);
  const tracking::TagDetector family(tracking::TagDetectorOptions{.family = room.family});
  std::vector<tracking::PlanarTarget> targets;
  for (const tracking::RoomTag& t : room.tags) {
    tracking::PlanarTarget p = tracking::apriltag_target(family, t.id, t.size);
    p.origin = t.position;
    p.world_from_target = t.world_from_tag;
    targets.push_back(std::move(p));
  }
  std::vector<std::vector<std::uint8_t>> frames;
  for (int f = 0; f < o.frames; ++f) {
    tracking::SyntheticViewSettings s;
    s.noise = o.noise;
    s.supersample = o.supersample;
    s.seed = static_cast<std::uint64_t>(f + 1);
    frames.push_back(tracking::render_targets(k, pose, targets, s));
  }
  return frames;
}

void run_synth(const SynthCli& o) {
  if (o.board.empty() == o.tags.empty())
    throw std::invalid_argument("--board: give exactly one of --board and --tags");
  const Scene scene = load_scene(o.scene);
  const auto cam = scene.cameras.find(o.camera);
  if (cam == scene.cameras.end() || cam->second.type != CameraType::Perspective)
    throw std::invalid_argument("--camera: scene has no perspective camera '" + o.camera + "'");
  const auto dims = parse_dims(o.res, 2, "--res");
  const tracking::CameraIntrinsics k =
      tracking::intrinsics_from_fov(cam->second.fov_y, dims[0], dims[1]);
  const auto frames =
      o.board.empty() ? tags_clip(o, k, tracking::pose_of(cam->second)) : board_clip(o, k);
  tracking::write_gray_clip(o.out, frames, k.width, k.height, 2.0);
  spdlog::info("{} frames of {}x{} ({}) through '{}' -> replay://{}", frames.size(), k.width,
               k.height, o.board.empty() ? "the room's tags" : "a board", o.camera, o.out);
}

void add_synth(CLI::App* calibrate) {
  auto o = std::make_shared<SynthCli>();
  auto* cmd = calibrate->add_subcommand(
      "synth",
      "Render a calibration clip through a scene's camera: a chessboard held before "
      "it (--board), or the room's tags seen from its place (--tags)");
  cmd->add_option("--scene", o->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  cmd->add_option("--camera", o->camera, "Its perspective camera")->capture_default_str();
  cmd->add_option("--res", o->res, "WxH")->capture_default_str();
  cmd->add_option("--board", o->board, "chessboard:COLSxROWS:SQUARE");
  cmd->add_option("--tags", o->tags, "tags.json: the room's tags")->check(CLI::ExistingFile);
  cmd->add_option("--frames", o->frames, "Frames of the tags")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  cmd->add_option("--noise", o->noise, "Read noise, 8-bit levels")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 64.0));
  cmd->add_option("--supersample", o->supersample, "Sub-pixel rays per axis")
      ->capture_default_str()
      ->check(CLI::Range(1, 16));
  cmd->add_option("--out", o->out, "Folder of PNG frames + timestamps.json (replay://)")
      ->required();
  cmd->callback([o] { run_synth(*o); });
}

}  // namespace

void add_calibrate_command(CLI::App& app) {
  auto* calibrate = app.add_subcommand(
      "calibrate", "Calibrate the tracker camera from footage (docs/tracking.md)");
  calibrate->require_subcommand(1);
  add_intrinsics(calibrate);
  add_pose(calibrate);
  add_response(calibrate);
  add_lights(calibrate);
  add_synth(calibrate);
}

}  // namespace tilf::cli
