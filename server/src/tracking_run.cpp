#include <tilf/render/light_state.hpp>
#include <tilf/server/tracking_run.hpp>

#include <stop_token>

namespace tilf::server {

void run_tracking(capture::FrameSource& source, tracking::LightTracker& tracker,
                  const TrackingRunOptions& options, const TrackingCallbacks& callbacks,
                  std::stop_token stop) {
  // Wakes a next() that waits (replay pacing, a camera's timeout): stopping is not held up by
  // the source.
  const std::stop_callback wake(stop, [&source] { source.cancel(); });
  while (!stop.stop_requested() &&
         (options.max_frames <= 0 || tracker.stats().frames < options.max_frames)) {
    const auto frame = source.next();
    if (!frame) break;
    if (callbacks.on_frame_start) callbacks.on_frame_start(*frame);
    for (const tracking::TrackerEvent& ev : tracker.process(*frame, options.exposure).events) {
      if (callbacks.on_event) callbacks.on_event(ev);
    }
    if (callbacks.on_frame) callbacks.on_frame(tracker);
  }
}

nlohmann::json tracker_light_state(const tracking::TrackerEvent& event) {
  return to_json(LightState{{event.state}});
}

nlohmann::json tracker_event_json(const tracking::TrackerEvent& ev) {
  nlohmann::json line = {{"type", tracking::event_kind_name(ev.kind)},
                         {"t_ns", ev.t_ns},
                         {"t", static_cast<double>(ev.t_ns) * 1e-9},
                         {"frame", ev.frame},
                         {"light", ev.light},
                         {"state", tracker_light_state(ev).at("lights").at(0)}};
  if (ev.settled) line["settled"] = true;
  return line;
}

nlohmann::json tracker_stats_json(const tracking::LightTracker& tracker, double wall_seconds) {
  const auto& s = tracker.stats();
  return {{"type", "stats"},
          {"frames", s.frames},
          {"detections", s.detections},
          {"rejected", s.rejected},
          {"ambiguous", s.ambiguous},
          {"events", s.events},
          {"lost", tracker.lost_lights()},
          {"fps", wall_seconds > 0.0 ? static_cast<double>(s.frames) / wall_seconds : 0.0},
          {"processing_fps", s.seconds > 0.0 ? static_cast<double>(s.frames) / s.seconds : 0.0}};
}

}  // namespace tilf::server
