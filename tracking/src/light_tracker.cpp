#include <tilf/tracking/brightness.hpp>
#include <tilf/tracking/light_tracker.hpp>

#include <glm/geometric.hpp>

#include <array>
#include <chrono>
#include <cmath>
#include <utility>

namespace tilf::tracking {
namespace {

constexpr double kAprilTagPixelOffset = 0.5;

}  // namespace

std::vector<std::string> light_ids(const TrackingConfig& config) {
  std::vector<std::string> ids;
  for (const auto& m : config.markers)
    ids.push_back(m.light);
  return ids;
}

LightTracker::LightTracker(TrackingConfig config)
    : config_(std::move(config)),
      detector_(detector_options(config_.detector)),
      changes_(light_ids(config_), config_.thresholds) {
  for (const auto& m : config_.markers) {
    markers_.push_back(
        MarkerState{PoseTrack(config_.pose.ambiguity_ratio, config_.pose.ambiguity_px,
                              config_.pose.switch_evidence),
                    m.reference_brightness, std::nullopt});
  }
}

void LightTracker::set_prior(const LightState& state) {
  for (const LightChange& c : state.lights) {
    for (std::size_t i = 0; i < config_.markers.size(); ++i) {
      if (config_.markers[i].light == c.id && c.direction)
        markers_[i].prior_direction = glm::normalize(*c.direction);
    }
  }
}

std::vector<std::string> LightTracker::lost_lights() const {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < changes_.lights().size(); ++i) {
    if (changes_.lost(i)) out.push_back(changes_.lights()[i]);
  }
  return out;
}

GrayView gray_view(const capture::Frame& frame, std::vector<std::uint8_t>& buffer) {
  if (frame.format == capture::PixelFormat::Gray8)
    return GrayView{frame.width, frame.height, frame.width, frame.pixels.data()};
  // BGR → luma with Rec. 601 weights in fixed point (what a mono tracker camera would see).
  const std::size_t n = static_cast<std::size_t>(frame.width) * frame.height;
  buffer.resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint8_t* p = &frame.pixels[3 * i];
    buffer[i] = static_cast<std::uint8_t>((29 * p[0] + 150 * p[1] + 77 * p[2] + 128) >> 8);
  }
  return GrayView{frame.width, frame.height, frame.width, buffer.data()};
}

std::array<glm::dvec2, 4> pose_corners(const TagDetection& det) {
  // AprilTag puts pixel centres at +0.5 (measured: lateral errors halve with the shift);
  // the camera model puts them at integers, as OpenCV's calibration does.
  std::array<glm::dvec2, 4> corners;
  for (int c = 0; c < 4; ++c)
    corners[c] = glm::dvec2(det.corners[c]) - glm::dvec2(kAprilTagPixelOffset);
  return corners;
}

FrameResult LightTracker::process(const capture::Frame& frame, std::optional<double> exposure) {
  return process(gray_view(frame, gray_), frame.timestamp_ns, exposure);
}

FrameResult LightTracker::process(const GrayView& image, std::int64_t t_ns,
                                  std::optional<double> exposure) {
  const auto t0 = std::chrono::steady_clock::now();
  const CameraIntrinsics k = config_.camera.intrinsics.scaled_to(image.width, image.height);
  const ExposureModel response{
      exposure.value_or(config_.camera.exposure), config_.camera.gamma,
      config_.camera.inverse_response.empty() ? nullptr : &config_.camera.inverse_response};
  FrameResult result;
  std::vector<std::optional<LightObservation>> observations(config_.markers.size());
  for (const TagDetection& det : detector_.detect(image)) {
    const MarkerConfig* marker = config_.find_marker(det.id);
    if (marker == nullptr) {
      ++stats_.unknown_ids;
      continue;
    }
    if (det.decision_margin < config_.detector.min_decision_margin) {
      ++stats_.rejected;
      continue;
    }
    const auto mi = static_cast<std::size_t>(marker - config_.markers.data());
    if (observations[mi]) continue;  // a second copy of one id: keep the first
    auto candidates = estimate_tag_poses(pose_corners(det), k, marker->size);
    if (candidates.empty()) continue;
    MarkerState& state = markers_[mi];
    const CameraPose& cam = config_.camera.pose;
    const auto light_direction = [&](const TagPose& p) {
      return Vec3(glm::normalize(cam.world_from_camera *
                                 (p.rotation * glm::dvec3(marker->light_direction))));
    };
    if (!state.pose.rotation() && state.prior_direction && candidates.size() == 2) {
      const float d0 = glm::dot(light_direction(candidates[0]), *state.prior_direction);
      const float d1 = glm::dot(light_direction(candidates[1]), *state.prior_direction);
      if (d1 > d0) std::swap(candidates[0], candidates[1]);
    }
    const PoseChoice choice = state.pose.choose(candidates);
    const TagPose& pose = candidates[choice.index];
    ++stats_.detections;
    stats_.ambiguous += choice.ambiguous ? 1 : 0;

    MarkerSighting s;
    s.marker_id = det.id;
    s.light_index = mi;
    s.pose = pose;
    s.ambiguous = choice.ambiguous;
    s.decision_margin = det.decision_margin;
    s.observation.position = Vec3(cam.to_world(pose.to_camera(glm::dvec3(marker->light_offset))));
    s.observation.direction = light_direction(pose);

    // Brightness: the patch's disc projected, measured on its inner part so that edge pixels
    // (partly patch, partly fixture, blurred by motion) stay out.
    const glm::dvec3 patch_cam = pose.to_camera(glm::dvec3(marker->patch.offset));
    if (patch_cam.z > 0.0) {
      const glm::dvec2 centre = project(k, patch_cam);
      const double radius_px = 0.6 * k.fx * marker->patch.radius / patch_cam.z;
      const PatchMeasurement pm = measure_disc(image, centre, radius_px, response);
      s.patch_radiance = pm.radiance;
      s.patch_saturated = pm.saturated;
      if (pm.pixels >= 3) {
        if (!state.reference && pm.radiance > 0.0) state.reference = pm.radiance;
        const double ref = state.reference.value_or(0.0);
        if (ref > 0.0) {
          const bool on = pm.radiance >= config_.thresholds.off_fraction * ref;
          s.observation.on = on;
          if (on)
            s.observation.intensity =
                static_cast<float>(marker->reference_intensity * pm.radiance / ref);
        }
      }
    }
    observations[mi] = s.observation;
    result.sightings.push_back(s);
  }
  result.events = changes_.update(t_ns, frame_index_++, observations);
  ++stats_.frames;
  stats_.events += static_cast<std::int64_t>(result.events.size());
  stats_.seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return result;
}

}  // namespace tilf::tracking
