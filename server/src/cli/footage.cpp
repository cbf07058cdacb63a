// `tilf footage synth`: synthetic tracker footage of a scene whose lights follow a scripted
// trajectory, with the markers of a tracking config mounted on them (docs/tracking.md).
#include <spdlog/spdlog.h>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/tracking/footage_markers.hpp>

#include <chrono>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct FootageOptions {
  std::string scene, trajectory, config, out;
  std::string camera = "tracker";
  std::string res;  // default: the tracking config's calibration size
  std::string codec = "ffv1";
  capture::FootageSettings settings;
};

void run_synth(FootageOptions o) {
  const Scene scene = load_scene(o.scene);
  const auto cam = scene.cameras.find(o.camera);
  if (cam == scene.cameras.end()) {
    std::string names;
    for (const auto& [name, c] : scene.cameras)
      names += " " + name;
    throw std::invalid_argument("--camera: scene has no camera '" + o.camera + "' (has:" + names +
                                ")");
  }
  const tracking::TrackingConfig config = tracking::load_tracking_config(o.config);
  for (const auto& m : config.markers) {
    if (scene.find_light(m.light) == nullptr)
      throw std::invalid_argument(o.config + ": markers: light '" + m.light +
                                  "' is not in the scene");
  }
  if (o.res.empty()) {
    o.settings.width = config.camera.intrinsics.width;
    o.settings.height = config.camera.intrinsics.height;
  } else {
    const auto dims = parse_dims(o.res, 2, "--res");
    o.settings.width = dims[0];
    o.settings.height = dims[1];
  }
  o.settings.exposure = config.camera.exposure;
  o.settings.gamma = config.camera.gamma;
  capture::Trajectory trajectory = capture::load_trajectory(o.trajectory, scene);
  const double fps = trajectory.fps;
  capture::FootageRenderer renderer(scene, cam->second, tracking::marker_mounts(config),
                                    std::move(trajectory), o.settings);
  const auto files = capture::footage_files(o.out);
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress;
  const int n = [&] {
    const ProgressLine line("footage synth", "frames", progress);
    return capture::write_footage(renderer, files, fps, o.codec, &progress);
  }();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("rendered {} frames of {}x{} in {:.2f} s -> {} (+ {}, {})", n, o.settings.width,
               o.settings.height, secs, files.video.string(), files.timestamps.filename().string(),
               files.truth.filename().string());
}

}  // namespace

void add_footage_command(CLI::App& app) {
  auto* footage = app.add_subcommand("footage", "Synthetic tracker footage");
  footage->require_subcommand(1);
  auto o = std::make_shared<FootageOptions>();
  auto& s = o->settings;
  auto* synth = footage->add_subcommand(
      "synth", "Render a scene's lights following a trajectory, with AprilTag markers on them");
  synth->add_option("--scene", o->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  synth->add_option("--trajectory", o->trajectory, "Trajectory JSON (docs/tracking.md)")
      ->required()
      ->check(CLI::ExistingFile);
  synth->add_option("--config", o->config, "Tracking config: markers, mounts, exposure")
      ->required()
      ->check(CLI::ExistingFile);
  synth->add_option("--camera", o->camera, "Scene camera to film with")->capture_default_str();
  synth
      ->add_option("--out", o->out,
                   "Video (.mkv); writes <out>.json timestamps and <out>.truth.json")
      ->required();
  synth->add_option("--res", o->res, "Resolution WxH (default: the config's calibration)");
  synth->add_option("--codec", o->codec, "ffv1 (lossless) or h264")
      ->capture_default_str()
      ->check(CLI::IsMember({"ffv1", "h264"}));
  synth->add_option("--spp", s.spp, "Background samples per pixel")
      ->capture_default_str()
      ->check(CLI::Range(1, 4096));
  synth->add_option("--max-depth", s.max_depth, "Background path depth")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  synth->add_flag("--static-background", s.static_background,
                  "Render the room once, not on every light change (fast test clips)");
  synth->add_option("--seed", s.seed, "Random seed (noise and background)")->capture_default_str();
  synth->add_option("--noise", s.noise, "Sensor noise σ, 8-bit levels")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 64.0));
  synth->add_option("--blur", s.blur_samples, "Motion-blur sub-frames (1: off)")
      ->capture_default_str()
      ->check(CLI::Range(1, 64));
  synth->add_option("--shutter", s.shutter, "Exposure time / frame interval")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 1.0));
  synth->add_option("--bloom", s.bloom, "Over-exposure bloom strength (0: off)")
      ->capture_default_str()
      ->check(CLI::Range(0.0, 100.0));
  synth->add_option("--bloom-radius", s.bloom_radius, "Bloom halo σ, pixels")
      ->capture_default_str()
      ->check(CLI::Range(0.5, 200.0));
  synth->add_option("--lamp-radiance", s.lamp_radiance, "Lamp glow radiance at intensity 1")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  synth
      ->add_option("--patch-radiance", s.patch_radiance, "Brightness patch radiance at intensity 1")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  synth->add_option("--marker-white", s.marker_white, "Marker white radiance")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  synth->callback([o] { run_synth(*o); });
}

}  // namespace tilf::cli
