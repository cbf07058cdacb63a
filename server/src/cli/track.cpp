// `tilf track`: runs the marker tracker over a frame source and prints JSON lines: one per
// emitted change (and lost/found marker), plus periodic stats.
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>
#include <tilf/capture/exposure_lock.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/tracking_run.hpp>
#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/tracker_exposure.hpp>

#include <chrono>
#include <cstdio>

#include "commands.hpp"

namespace tilf::cli {
namespace {

struct TrackOptions {
  std::string source, config, scene;
  int stats_every = 30;  // frames
  std::int64_t max_frames = 0;
  double exposure = 0.0;
  bool auto_exposure = false;
};

void print_line(const nlohmann::json& j) {
  std::fputs((j.dump() + "\n").c_str(), stdout);
  std::fflush(stdout);  // consumers read the stream live
}

// Which parts of the config were measured (calibration files) and which typed, on stderr.
void report_sources(const tracking::TrackingConfig& config, const std::string& path) {
  bool intrinsics = false, pose = false;
  for (const auto& s : config.sources) {
    spdlog::info("config: {} from {}", s.part, s.file);
    intrinsics = intrinsics || s.part == "camera.intrinsics";
    pose = pose || s.part == "camera.pose";
  }
  if (!intrinsics) spdlog::info("config: camera.intrinsics typed in {}", path);
  if (!pose) spdlog::info("config: camera.pose typed in {}", path);
}

void run_track(const TrackOptions& o) {
  const tracking::TrackingConfig config = tracking::load_tracking_config(o.config);
  report_sources(config, o.config);
  tracking::LightTracker tracker(config);
  if (!o.scene.empty()) tracker.set_prior(current_light_state(load_scene(o.scene)));
  const auto source = capture::open_frame_source(o.source);
  const tracking::TrackerExposure exposure =
      tracking::settle_exposure(*source, config.camera, o.auto_exposure);
  if (exposure.estimating) {
    spdlog::warn("{}", exposure.message);
  } else {
    spdlog::info("{}", exposure.message);
  }
  const auto t0 = std::chrono::steady_clock::now();
  const auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  server::TrackingRunOptions run;
  run.max_frames = o.max_frames;
  run.exposure = exposure.exposure;
  if (o.exposure > 0.0) run.exposure = o.exposure;
  server::TrackingCallbacks callbacks;
  callbacks.on_event = [](const tracking::TrackerEvent& ev) {
    print_line(server::tracker_event_json(ev));
  };
  callbacks.on_frame = [&](const tracking::LightTracker& t) {
    if (o.stats_every > 0 && t.stats().frames % o.stats_every == 0)
      print_line(server::tracker_stats_json(t, wall()));
  };
  server::run_tracking(*source, tracker, run, callbacks);
  if (exposure.locked) {
    const std::string failed = source->exposure_control()->restore();
    if (!failed.empty()) spdlog::warn("exposure not set back: {}", failed);
  }
  nlohmann::json last = server::tracker_stats_json(tracker, wall());
  last["final"] = true;
  print_line(last);
}

}  // namespace

void add_track_command(CLI::App& app) {
  auto o = std::make_shared<TrackOptions>();
  auto* track = app.add_subcommand(
      "track", "Track the lights' markers in a frame source; print changes as JSON lines");
  track
      ->add_option(
          "--source", o->source,
          "Frame source URI: v4l2:///dev/videoN, libcamera://ID, replay://clip.mkv?pace=asap")
      ->required();
  track->add_option("--config", o->config, "Tracking config JSON (docs/tracking.md)")
      ->required()
      ->check(CLI::ExistingFile);
  track
      ->add_option("--scene", o->scene,
                   "Scene JSON: its light states are the prior for the first sightings")
      ->check(CLI::ExistingFile);
  track
      ->add_option("--stats-every", o->stats_every,
                   "Print stats every N frames (0: only at the end)")
      ->capture_default_str()
      ->check(CLI::NonNegativeNumber);
  track
      ->add_option("--max-frames", o->max_frames,
                   "Stop after N frames (0: at the end of the source)")
      ->check(CLI::NonNegativeNumber);
  track->add_option("--exposure", o->exposure, "Exposure of the frames (default: the config's)")
      ->check(CLI::PositiveNumber);
  track->add_flag("--auto-exposure", o->auto_exposure,
                  "Track a live camera without camera.lock (brightness is then an estimate)");
  track->callback([o] { run_track(*o); });
}

}  // namespace tilf::cli
