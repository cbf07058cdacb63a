// `tilf calibrate intrinsics|synth`: the tracker camera's numbers measured, not typed
// (docs/tracking.md, "Calibration"): its intrinsics from views of a chessboard, and synthetic
// calibration clips rendered through a scene's camera to exercise it.
#include <spdlog/spdlog.h>
#include <tilf/capture/frame_source.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/tracking/calibration_frames.hpp>
#include <tilf/tracking/camera_files.hpp>
#include <tilf/tracking/intrinsics_calibration.hpp>
#include <tilf/tracking/synthetic_targets.hpp>

#include <filesystem>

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

// ---- synth ----

struct SynthCli {
  std::string scene, camera = "tracker", res = "1280x720", board, out;
  double noise = 1.0;
  int supersample = 2;
};

void run_synth(const SynthCli& o) {
  const Scene scene = load_scene(o.scene);
  const auto cam = scene.cameras.find(o.camera);
  if (cam == scene.cameras.end())
    throw std::invalid_argument("--camera: scene has no camera '" + o.camera + "'");
  const auto dims = parse_dims(o.res, 2, "--res");
  const tracking::CameraIntrinsics k =
      tracking::intrinsics_from_fov(cam->second.fov_y, dims[0], dims[1]);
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
  tracking::write_gray_clip(o.out, frames, k.width, k.height, 2.0);
  spdlog::info("{} board views of {}x{} through '{}' -> replay://{}", frames.size(), k.width,
               k.height, o.camera, o.out);
}

void add_synth(CLI::App* calibrate) {
  auto o = std::make_shared<SynthCli>();
  auto* cmd = calibrate->add_subcommand(
      "synth", "Render a calibration clip: a chessboard held before a scene's camera");
  cmd->add_option("--scene", o->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  cmd->add_option("--camera", o->camera, "Its perspective camera")->capture_default_str();
  cmd->add_option("--res", o->res, "WxH")->capture_default_str();
  cmd->add_option("--board", o->board, "chessboard:COLSxROWS:SQUARE")->required();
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
  add_synth(calibrate);
}

}  // namespace tilf::cli
