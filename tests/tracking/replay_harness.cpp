#include "replay_harness.hpp"

#include <tilf/capture/frame_source.hpp>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace tilf::tracking::test {
namespace {

double median(std::vector<double> v) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, static_cast<std::size_t>(p * v.size()))];
}

const LightChange& find(const LightState& s, const std::string& id) {
  for (const auto& l : s.lights) {
    if (l.id == id) return l;
  }
  throw std::runtime_error("truth has no light " + id);
}

int frame_at(double t, double fps) {
  return static_cast<int>(std::ceil(t * fps - 1e-6));
}

}  // namespace

ReplayReport replay_and_evaluate(const capture::FootageFiles& files, const TrackingConfig& config,
                                 const Scene& scene, const capture::Trajectory& trajectory) {
  const capture::FootageTruth truth = capture::read_footage_truth(files.truth);
  LightTracker tracker(config);
  tracker.set_prior(current_light_state(scene));
  const auto source = capture::open_frame_source("replay://" + files.video.string() +
                                                 "?timestamps=" + files.timestamps.string() +
                                                 "&pace=asap&output=gray");
  const auto lights = light_ids(config);
  std::vector<std::vector<std::optional<LightChange>>> emitted;  // [frame][light]
  std::vector<TrackerEvent> events;
  while (auto frame = source->next()) {
    for (auto& ev : tracker.process(*frame).events)
      events.push_back(std::move(ev));
    std::vector<std::optional<LightChange>> row;
    for (std::size_t i = 0; i < lights.size(); ++i)
      row.push_back(tracker.changes().emitted(i));
    emitted.push_back(std::move(row));
  }
  ReplayReport r;
  r.frames = static_cast<int>(emitted.size());
  r.tracker_fps =
      tracker.stats().seconds > 0 ? tracker.stats().frames / tracker.stats().seconds : 0;
  if (r.frames != static_cast<int>(truth.frames.size()))
    throw std::runtime_error("replayed " + std::to_string(r.frames) + " frames, truth has " +
                             std::to_string(truth.frames.size()));
  const double fps = trajectory.fps;
  const auto& th = config.thresholds;
  const int warmup = th.confirm_frames + th.settle_frames + 2;
  const int tail = th.confirm_frames + th.settle_frames + 2;
  // Per light: frames where it changes (event start .. end + tail).
  std::map<std::string, std::vector<std::pair<int, int>>> windows;
  for (const auto& ev : trajectory.events)
    windows[ev.target.id].push_back(
        {frame_at(ev.t, fps), frame_at(ev.t + ev.duration, fps) + tail});
  const auto in_window = [&](const std::string& id, int f) {
    for (const auto& [a, b] : windows[id]) {
      if (f >= a && f <= b) return true;
    }
    return false;
  };
  const glm::dvec3 cam = config.camera.pose.position;
  std::vector<double> pos, pos3, dir, inten;
  std::map<std::string, std::vector<double>> pos_by_light, dir_by_light;
  for (int f = warmup; f < r.frames; ++f) {
    for (std::size_t i = 0; i < lights.size(); ++i) {
      if (in_window(lights[i], f) || !emitted[f][i]) continue;
      const LightChange& e = *emitted[f][i];
      const LightChange& t = find(truth.frames[f], lights[i]);
      const double err = glm::length(*e.position - *t.position);
      pos.push_back(err);
      pos_by_light[lights[i]].push_back(err);
      pos3.push_back(err * 3.0 / glm::length(glm::dvec3(*t.position) - cam));
      dir.push_back(
          glm::degrees(std::acos(std::clamp(glm::dot(*e.direction, *t.direction), -1.0f, 1.0f))));
      dir_by_light[lights[i]].push_back(dir.back());
      if (e.on.value_or(true) != t.on.value_or(true)) ++r.on_mismatches;
      if (t.on.value_or(true) && e.intensity)
        inten.push_back(std::abs(*e.intensity - *t.intensity) / *t.intensity);
    }
  }
  r.median_position_error = median(pos);
  r.median_position_error_3m = median(pos3);
  r.p95_position_error = percentile(pos, 0.95);
  r.median_direction_error_deg = median(dir);
  r.median_intensity_error = median(inten);
  r.max_intensity_error = inten.empty() ? 0.0 : *std::max_element(inten.begin(), inten.end());
  for (const auto& [id, v] : pos_by_light)
    r.median_position_error_by_light[id] = median(v);
  for (const auto& [id, v] : dir_by_light)
    r.median_direction_error_by_light[id] = median(v);

  std::ostringstream out;
  for (const auto& ev : trajectory.events) {
    const int start = frame_at(ev.t, fps);
    // A ramp is detectable once the truth has moved beyond the configured threshold.
    int detectable = start;
    if (ev.duration > 0.0 && !ev.target.on && !ev.target.intensity) {
      const LightChange& t0 = find(truth.frames[std::max(0, start - 1)], ev.target.id);
      for (int f = start; f < r.frames; ++f) {
        const LightChange& t = find(truth.frames[f], ev.target.id);
        const double moved = glm::length(*t.position - *t0.position);
        const double turned =
            glm::degrees(std::acos(std::clamp(glm::dot(*t.direction, *t0.direction), -1.0f, 1.0f)));
        if (moved > th.position || turned > th.direction_deg) {
          detectable = f;
          break;
        }
      }
    }
    int latency = -1;
    for (const auto& e : events) {
      if (e.kind == TrackerEvent::Kind::Change && e.light == ev.target.id && e.frame >= start) {
        latency = static_cast<int>(e.frame) - detectable;
        break;
      }
    }
    r.latencies.push_back(latency);
    if (latency < 0) ++r.missed_events;
    r.max_latency = std::max(r.max_latency, latency);
    out << "  event t=" << ev.t << " " << ev.target.id << ": latency " << latency << " frames\n";
  }
  for (const auto& e : events) {
    if (e.kind == TrackerEvent::Kind::Lost) ++r.lost_events;
    if (e.kind != TrackerEvent::Kind::Change || e.frame < warmup) continue;
    if (!in_window(e.light, static_cast<int>(e.frame))) {
      ++r.false_changes;
      out << "  false change: frame " << e.frame << " " << e.light << (e.settled ? " (settle)" : "")
          << "\n";
    }
  }
  std::ostringstream head;
  head << "frames " << r.frames << ", tracker " << r.tracker_fps << " fps\n"
       << "position error: median " << r.median_position_error * 100
       << " cm (scaled to 3 m: " << r.median_position_error_3m * 100 << " cm), p95 "
       << r.p95_position_error * 100 << " cm\n";
  for (const auto& [id, v] : r.median_position_error_by_light)
    head << "  " << id << ": median " << v * 100 << " cm, direction "
         << r.median_direction_error_by_light[id] << " deg, camera distance "
         << glm::length(glm::dvec3(*find(truth.frames.back(), id).position) - cam) << " m\n";
  head << "direction error: median " << r.median_direction_error_deg << " deg\n"
       << "intensity error: median " << r.median_intensity_error * 100 << " %, max "
       << r.max_intensity_error * 100 << " %\n"
       << "on/off mismatches " << r.on_mismatches << ", max latency " << r.max_latency
       << " frames, missed " << r.missed_events << ", false changes " << r.false_changes
       << ", lost events " << r.lost_events << "\n";
  r.text = head.str() + out.str();
  return r;
}

}  // namespace tilf::tracking::test
