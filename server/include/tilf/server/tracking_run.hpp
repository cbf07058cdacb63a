#pragma once
// The tracking loop that `tilf track` and the service's live sessions share: frames from a
// source through a LightTracker until the source ends, a frame limit or a stop request, and
// the JSON forms of what comes out of it.
#include <tilf/capture/frame_source.hpp>
#include <tilf/tracking/light_tracker.hpp>

#include <cstdint>
#include <functional>
#include <nlohmann/json.hpp>
#include <optional>
#include <stop_token>

namespace tilf::server {

struct TrackingRunOptions {
  std::int64_t max_frames = 0;     // 0: until the source ends
  std::optional<double> exposure;  // of the frames; unset: the config's
};

struct TrackingCallbacks {
  std::function<void(const capture::Frame&)> on_frame_start;    // before the frame's events
  std::function<void(const tracking::TrackerEvent&)> on_event;  // every emitted event
  std::function<void(const tracking::LightTracker&)> on_frame;  // after each frame
};

// Blocks until the end of the source, max_frames or stop; a FrameSourceError from the source
// propagates (the frames before it were processed). A stop request cancels the source, so it
// returns within a frame's processing time, not the source's wait for its next frame.
void run_tracking(capture::FrameSource& source, tracking::LightTracker& tracker,
                  const TrackingRunOptions& options, const TrackingCallbacks& callbacks,
                  std::stop_token stop = {});

// The line `tilf track` prints for an event: type, t_ns, t, frame, light, state (, settled).
nlohmann::json tracker_event_json(const tracking::TrackerEvent& event);
// The event's light as a light-state document {"lights": [state]} (what the timeline takes).
nlohmann::json tracker_light_state(const tracking::TrackerEvent& event);
// Frame, detection and event counts and rates (wall_seconds: since the run started).
nlohmann::json tracker_stats_json(const tracking::LightTracker& tracker, double wall_seconds);

}  // namespace tilf::server
