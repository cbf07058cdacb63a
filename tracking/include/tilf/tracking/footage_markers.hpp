#pragma once
// The markers of a tracking config as synthetic footage draws them (capture must not depend on
// tracking, so the cell patterns and mounts are handed to it from here).
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <vector>

namespace tilf::tracking {

std::vector<capture::MarkerMount> marker_mounts(const TrackingConfig& config);

}  // namespace tilf::tracking
