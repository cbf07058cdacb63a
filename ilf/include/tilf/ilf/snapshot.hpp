#pragma once
// A snapshot of the temporal ILF (DESIGN.md §5.5): the static table, the change of each wall
// patch's radiance since the capture, and the light models at one light state. Nothing is
// rewritten per change: an entry's value is computed when it is read, from the table and the
// per-UPoint radiance vectors of the capture and of the state. Cheap to copy (shared data).
#include <tilf/ilf/ilf.hpp>
#include <tilf/ilf/upoints.hpp>

#include <memory>
#include <vector>

namespace tilf::ilf {

// What every snapshot of one DCP shares: the capture and its links to the UPoints.
struct SnapshotBase {
  std::shared_ptr<const Ilf> ilf;
  EntryLinks links;
  // Model radiance per UPoint under the captured state, at `levels` blur levels (level-major:
  // level · upoint_count + k; level 0 sharp, level i blurred over i UPoint spacings).
  std::vector<Rgb> captured;
  std::size_t upoint_count = 0;
  int levels = 1;
  std::vector<float> level;  // per entry: the capture's blur there, a continuous level

  // A UPoint field (level-major like captured) read for entry e at blur level lv.
  Rgb interpolate(const std::vector<Rgb>& field, std::size_t e, float lv) const {
    const int l0 = std::min(static_cast<int>(lv), levels - 1);
    const int l1 = std::min(l0 + 1, levels - 1);
    const float f = lv - static_cast<float>(l0);
    Rgb out(0.0f);
    for (int s = 0; s < kLinks; ++s) {
      const float w = links.weight[e][s];
      if (!(w > 0.0f)) continue;
      const std::size_t k = links.upoint[e][s];
      out += w * ((1.0f - f) * field[l0 * upoint_count + k] + f * field[l1 * upoint_count + k]);
    }
    return out;
  }
};

class Snapshot final : public IncidentLight {
 public:
  // max_gain: per channel, the largest factor by which any light's state brightened since the
  // capture (see entry()).
  Snapshot(std::shared_ptr<const SnapshotBase> base,
           std::shared_ptr<const std::vector<Rgb>> radiance, std::vector<Light> lights,
           Rgb max_gain);

  // The predicted radiance of table entry e: what a new capture would store there, the wall
  // behind a lamp for entries that saw one (direct light comes from lights()).
  Rgb entry(std::size_t e) const;
  // As Ilf::lookup; include_lights adds the radiance of the light models the ray hits first.
  Rgb lookup(const Vec3& origin, const Vec3& dir, bool include_lights = false) const;
  Rgb radiance(const Ray& ray) const override { return lookup(ray.origin, ray.dir, false); }

  const std::vector<Light>& lights() const { return lights_; }
  const Layout& layout() const { return base_->ilf->layout; }
  // Sharp (level 0) model radiance per UPoint.
  std::span<const Rgb> upoint_radiance() const {
    return std::span<const Rgb>(radiance_->data(), base_->upoint_count);
  }

  // The whole table at this state, as an ILF a new capture would give: entries whose lines
  // meet a light model now are flagged as lights, the others as walls.
  Ilf materialize() const;

 private:
  std::shared_ptr<const SnapshotBase> base_;
  std::shared_ptr<const std::vector<Rgb>> radiance_;
  std::vector<Light> lights_;
  Rgb max_gain_{1.0f};
};

}  // namespace tilf::ilf
