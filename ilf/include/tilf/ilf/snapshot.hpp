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
  std::vector<Rgb> captured;  // model radiance per UPoint under the captured state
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
  std::span<const Rgb> upoint_radiance() const { return *radiance_; }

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
