#include <tilf/tracking/footage_markers.hpp>
#include <tilf/tracking/tag_detector.hpp>

namespace tilf::tracking {

std::vector<capture::MarkerMount> marker_mounts(const TrackingConfig& config) {
  const TagDetector family(TagDetectorOptions{.family = config.detector.family});
  std::vector<capture::MarkerMount> out;
  for (const MarkerConfig& m : config.markers) {
    const TagDetector::Cells cells = family.tag_cells(m.id);
    capture::MarkerMount mount;
    mount.light = m.light;
    mount.side = cells.side;
    mount.cells = cells.values;
    mount.size = m.size;
    mount.light_offset = m.light_offset;
    mount.light_direction = m.light_direction;
    mount.patch_offset = m.patch.offset;
    mount.patch_radius = m.patch.radius;
    out.push_back(std::move(mount));
  }
  return out;
}

}  // namespace tilf::tracking
