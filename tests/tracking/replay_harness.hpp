#pragma once
// Replay integration: footage generated from a scene + trajectory + tracking config, written
// to disk, replayed through a replay:// frame source into the tracker, and the emitted light
// states compared with the footage's ground truth.
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/tracking/light_tracker.hpp>

#include <filesystem>
#include <map>
#include <string>
#include <vector>

namespace tilf::tracking::test {

struct ReplayReport {
  int frames = 0;
  // Still frames (outside each light's change windows, after warm-up): the tracker's current
  // emitted state against the truth.
  double median_position_error = 0.0;     // m
  double median_position_error_3m = 0.0;  // each error scaled by 3 m / camera distance
  double p95_position_error = 0.0;
  double median_direction_error_deg = 0.0;
  double median_intensity_error = 0.0;  // relative, lights on
  double max_intensity_error = 0.0;
  int on_mismatches = 0;
  // Scripted events: frames from the event (or from when a ramp first exceeds the configured
  // threshold) to the first emitted change of that light; -1 if never.
  std::vector<int> latencies;
  int max_latency = 0;
  int missed_events = 0;
  int false_changes = 0;  // changes emitted while the light was still
  int lost_events = 0;
  double tracker_fps = 0.0;
  std::map<std::string, double> median_position_error_by_light;
  std::map<std::string, double> median_direction_error_by_light;
  std::string text;  // human-readable summary
};

// Replays an existing clip (video + sidecars as footage_files() names them).
ReplayReport replay_and_evaluate(const capture::FootageFiles& files, const TrackingConfig& config,
                                 const Scene& scene, const capture::Trajectory& trajectory);

}  // namespace tilf::tracking::test
