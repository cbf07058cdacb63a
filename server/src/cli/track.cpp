// `tilf track`: runs the marker tracker over a frame source and prints JSON lines: one per
// emitted change (and lost/found marker), plus periodic stats.
#include <nlohmann/json.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>
#include <tilf/tracking/light_tracker.hpp>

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
};

void print_line(const nlohmann::json& j) {
  std::fputs((j.dump() + "\n").c_str(), stdout);
  std::fflush(stdout);  // consumers read the stream live
}

nlohmann::json stats_json(const tracking::LightTracker& tracker, double wall_seconds) {
  const auto& s = tracker.stats();
  return {{"type", "stats"},
          {"frames", s.frames},
          {"detections", s.detections},
          {"rejected", s.rejected},
          {"ambiguous", s.ambiguous},
          {"events", s.events},
          {"lost", tracker.lost_lights()},
          {"fps", wall_seconds > 0.0 ? s.frames / wall_seconds : 0.0},
          {"processing_fps", s.seconds > 0.0 ? s.frames / s.seconds : 0.0}};
}

void run_track(const TrackOptions& o) {
  tracking::LightTracker tracker(tracking::load_tracking_config(o.config));
  if (!o.scene.empty()) tracker.set_prior(current_light_state(load_scene(o.scene)));
  const auto source = capture::open_frame_source(o.source);
  const auto t0 = std::chrono::steady_clock::now();
  const auto wall = [&] {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  const std::optional<double> exposure =
      o.exposure > 0.0 ? std::optional<double>(o.exposure) : std::nullopt;
  while (o.max_frames <= 0 || tracker.stats().frames < o.max_frames) {
    const auto frame = source->next();
    if (!frame) break;
    for (const auto& ev : tracker.process(*frame, exposure).events) {
      nlohmann::json line = {{"type", tracking::event_kind_name(ev.kind)},
                             {"t_ns", ev.t_ns},
                             {"t", static_cast<double>(ev.t_ns) * 1e-9},
                             {"frame", ev.frame},
                             {"light", ev.light},
                             {"state", to_json(LightState{{ev.state}}).at("lights").at(0)}};
      if (ev.settled) line["settled"] = true;
      print_line(line);
    }
    if (o.stats_every > 0 && tracker.stats().frames % o.stats_every == 0)
      print_line(stats_json(tracker, wall()));
  }
  nlohmann::json last = stats_json(tracker, wall());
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
  track->callback([o] { run_track(*o); });
}

}  // namespace tilf::cli
