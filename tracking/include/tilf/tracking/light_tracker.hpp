#pragma once
// The tracking pipeline for one camera: AprilTag detection → decision-margin gating → tag pose
// (ambiguity resolved per marker) → marker → light transform into the scene frame → patch
// brightness → intensity, then the change detector. One frame in, the emitted events out.
#include <tilf/capture/frame_source.hpp>
#include <tilf/tracking/change_detector.hpp>
#include <tilf/tracking/tag_detector.hpp>
#include <tilf/tracking/tag_pose.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <cstdint>
#include <optional>
#include <vector>

namespace tilf::tracking {

// What one marker gave in one frame, before change detection.
struct MarkerSighting {
  int marker_id = -1;
  std::size_t light_index = 0;
  TagPose pose;  // the chosen solution
  bool ambiguous = false;
  float decision_margin = 0.0f;
  LightObservation observation;
  double patch_radiance = 0.0;
  int patch_saturated = 0;
};

struct TrackerStats {
  std::int64_t frames = 0;
  std::int64_t detections = 0;  // accepted (configured id, margin above the gate)
  std::int64_t rejected = 0;    // below the decision-margin gate
  std::int64_t unknown_ids = 0;
  std::int64_t ambiguous = 0;
  std::int64_t events = 0;
  double seconds = 0.0;  // processing time, summed
};

struct FrameResult {
  std::vector<TrackerEvent> events;
  std::vector<MarkerSighting> sightings;
};

class LightTracker {
 public:
  explicit LightTracker(TrackingConfig config);

  // Where the lights are believed to start (typically the scene file's state). The first
  // sighting of a marker then takes the pose solution whose light direction is nearest the
  // prior: a far, nearly fronto-parallel tag gives two almost equally good poses, and a wrong
  // first pick would otherwise persist until the evidence against it accumulates.
  void set_prior(const LightState& state);

  // exposure overrides the config's for this frame (auto-exposure cameras report it).
  FrameResult process(const GrayView& image, std::int64_t t_ns,
                      std::optional<double> exposure = std::nullopt);
  FrameResult process(const capture::Frame& frame, std::optional<double> exposure = std::nullopt);

  const TrackerStats& stats() const { return stats_; }
  const ChangeDetector& changes() const { return changes_; }
  const TrackingConfig& config() const { return config_; }
  // Lights whose markers are currently lost.
  std::vector<std::string> lost_lights() const;

 private:
  struct MarkerState {
    PoseTrack pose;                   // resolves the two-solution ambiguity over time
    std::optional<double> reference;  // patch radiance at reference_intensity
    std::optional<Vec3> prior_direction;
  };

  TrackingConfig config_;
  TagDetector detector_;
  ChangeDetector changes_;
  std::vector<MarkerState> markers_;  // parallel to config_.markers
  TrackerStats stats_;
  std::int64_t frame_index_ = 0;
  std::vector<std::uint8_t> gray_;  // conversion buffer for colour frames
};

std::vector<std::string> light_ids(const TrackingConfig& config);

// A frame as 8-bit gray: Gray8 frames in place, BGR converted into buffer (Rec. 601 luma).
GrayView gray_view(const capture::Frame& frame, std::vector<std::uint8_t>& buffer);

// A detection's corners in the camera model's pixel convention, for estimate_tag_poses.
std::array<glm::dvec2, 4> pose_corners(const TagDetection& det);

}  // namespace tilf::tracking
