#pragma once
// Temporal filtering and change detection: per light, the tracker's per-frame observations go
// in; only meaningful changes come out. A change is emitted when the observation differs from
// the last emitted state beyond a threshold (position, direction, intensity, on/off) for
// confirm_frames consecutive frames; the emitted state is the mean of those frames. Once a
// light has been still for settle_frames, the mean of the still frames is emitted once if it
// moved more than settle_fraction × threshold (noise averaged away after a move). A light
// whose marker is missed for lost_frames is reported lost and holds its last state.
// Thresholds adapt to each marker's measurement noise: the scatter of still frames around the
// emitted state (an exponential moving average of the squared deviation) times noise_factor
// raises a threshold where a far or small marker is noisier than the configured value allows,
// so that noise never passes for a change; near markers keep the configured thresholds.
#include <tilf/render/light_state.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

namespace tilf::tracking {

struct LightObservation {
  Vec3 position{0.0f};
  Vec3 direction{0.0f, -1.0f, 0.0f};
  std::optional<float> intensity;  // unset: brightness not measurable in this frame
  std::optional<bool> on;
};

struct TrackerEvent {
  enum class Kind { Change, Lost, Found };
  Kind kind = Kind::Change;
  std::int64_t t_ns = 0;
  std::int64_t frame = 0;
  std::string light;
  LightChange state;     // Change: the full emitted state; Lost/Found: the held state
  bool settled = false;  // a refinement after the light came to rest
};

const char* event_kind_name(TrackerEvent::Kind kind);

class ChangeDetector {
 public:
  ChangeDetector(std::vector<std::string> lights, const ChangeThresholds& thresholds);

  // One frame: observations[i] for lights[i], nullopt where its marker was not seen.
  std::vector<TrackerEvent> update(
      std::int64_t t_ns, std::int64_t frame,
      const std::vector<std::optional<LightObservation>>& observations);

  // The last emitted state of light i (nullopt before the first emission).
  const std::optional<LightChange>& emitted(std::size_t i) const { return tracks_[i].emitted; }
  bool lost(std::size_t i) const { return tracks_[i].lost; }
  // The thresholds currently applied to light i (configured, or raised by its noise).
  ChangeThresholds effective_thresholds(std::size_t i) const;
  const std::vector<std::string>& lights() const { return lights_; }

 private:
  // Running mean of observations (direction summed, normalised on read).
  struct Accumulator {
    int count = 0;
    glm::dvec3 position{0.0};
    glm::dvec3 direction{0.0};
    double intensity = 0.0;
    int intensity_count = 0;
    int on_count = 0, off_count = 0;
    void add(const LightObservation& o);
    void clear() { *this = {}; }
    // The mean as a full state, keeping fallback's fields that no observation measured.
    LightChange mean(const std::string& id, const std::optional<LightChange>& fallback) const;
  };
  // Effective thresholds of one track (configured, raised to noise_factor × its noise).
  struct Noise {
    double position2 = 0.0, direction2 = 0.0, intensity2 = 0.0;  // EMA of squared deviations
    int samples = 0;
  };
  struct Limits {
    float position, direction_deg, intensity;
  };
  struct Track {
    std::optional<LightChange> emitted;
    Noise noise;
    Accumulator pending;  // consecutive frames beyond a threshold
    Accumulator still;    // frames within thresholds since the last emission
    bool settled = false;
    int missed = 0;
    bool lost = false;
  };
  Limits limits(const Track& track) const;
  void learn_noise(Track& track, const LightObservation& o) const;
  bool differs(const LightChange& emitted, const LightObservation& o, const Limits& l,
               float scale) const;
  bool differs(const LightChange& emitted, const LightChange& mean, const Limits& l,
               float scale) const;

  std::vector<std::string> lights_;
  ChangeThresholds thresholds_;
  std::vector<Track> tracks_;
};

}  // namespace tilf::tracking
