#pragma once
// A snapshot of the temporal ILF (DESIGN.md §5.5): the static table, the change of each wall
// patch's radiance since the capture, and the light models at one light state. Nothing is
// rewritten per change: an entry's value is computed when it is read, from the table and the
// per-UPoint radiance vectors of the capture and of the state. Cheap to copy (shared data).
#include <tilf/ilf/capture_views.hpp>
#include <tilf/ilf/ilf.hpp>
#include <tilf/ilf/upoints.hpp>

#include <memory>
#include <vector>

namespace tilf::ilf {

// The model's radiance at one light state, in the two forms the entries read it through.
struct SnapshotFields {
  std::vector<Rgb> total;   // per UPoint, every bounce
  std::vector<Rgb> pixels;  // every bounce per probe pixel as the capture saw it (CaptureViews)
};

// What every snapshot of one DCP shares: the capture, its links to the UPoints, the capture's
// views, and the model at capture (under the capture state).
struct SnapshotBase {
  std::shared_ptr<const Ilf> ilf;
  EntryLinks links;
  std::shared_ptr<const CaptureViews> views;
  SnapshotFields at_capture;

  // The model for entry e, as the capture would have seen it: through the capture's views of
  // the entry's wall point (from the UPoints where no view is recorded).
  Rgb model(const SnapshotFields& f, std::size_t e) const {
    if (!links.has_links(e)) return Rgb(0.0f);
    if (views != nullptr && views->viewed(e)) return views->blend(f.pixels, e, line(e));
    return interpolate(f.total, e);
  }

  // model(then, e) and model(now, e), the views' taps found once; known: e's line(e), if the
  // caller has it at hand.
  std::array<Rgb, 2> models(const SnapshotFields& then, const SnapshotFields& now, std::size_t e,
                            const EntryLine* known = nullptr) const {
    if (!links.has_links(e)) return {Rgb(0.0f), Rgb(0.0f)};
    if (views != nullptr && views->viewed(e))
      return views->blend(then.pixels, now.pixels, e, known != nullptr ? *known : line(e));
    return {interpolate(then.total, e), interpolate(now.total, e)};
  }

  // The wall table entry e's line meets through the room's surfaces alone (behind the lamp
  // the capture saw there, if any): the links' where they hold it, else the ILF's hit record,
  // which names the same wall (Dcp keeps the links' wall wherever it does not).
  HitRecord wall(std::size_t e) const {
    if (links.kept(e))
      return {links.distance(e), static_cast<std::int32_t>(links.surface(e)), -1, HitKind::Wall, 0};
    return ilf->hits[e];
  }

  // Entry e's line, as its views look along it.
  EntryLine line(std::size_t e) const {
    return entry_line(*ilf, e, ilf->atlas != nullptr ? INFINITY : wall(e).distance);
  }

  // A UPoint field read for entry e.
  Rgb interpolate(const std::vector<Rgb>& field, std::size_t e) const {
    Rgb out(0.0f);
    for (int s = 0; s < kLinks; ++s) {
      const float w = links.weight(e, s);
      if (w > 0.0f) out += w * field[links.upoint(e, s)];
    }
    return out;
  }
};

class Snapshot final : public IncidentLight {
 public:
  // max_gain: per channel, the largest factor by which any light's state brightened since the
  // capture (see entry()).
  Snapshot(std::shared_ptr<const SnapshotBase> base, std::shared_ptr<const SnapshotFields> now,
           std::vector<Light> lights, Rgb max_gain);

  // The predicted radiance of sample e (a table entry or atlas texel, Ilf::sample): what a new
  // capture would store there, the wall behind a lamp for entries that saw one (direct light
  // comes from lights()); an atlas texel as sharp as its own wall point, where the capture's
  // views blurred it and the model explains the blur.
  Rgb entry(std::size_t e) const { return entry(e, nullptr); }
  // The model alone for entry e, as the capture would have seen it (no captured texture):
  // what entry() compares with the capture's model to scale the table.
  Rgb model(std::size_t e) const;
  // As Ilf::lookup; include_lights adds the radiance of the light models the ray hits first.
  Rgb lookup(const Vec3& origin, const Vec3& dir, bool include_lights = false) const;
  Rgb radiance(const Ray& ray) const override { return lookup(ray.origin, ray.dir, false); }
  bool answers_anywhere() const override { return base_->ilf->answers_anywhere(); }

  const std::vector<Light>& lights() const { return lights_; }
  const Layout& layout() const { return base_->ilf->layout; }
  // Model radiance per UPoint, every bounce.
  std::span<const Rgb> upoint_radiance() const { return now_->total; }
  // What this snapshot holds beside what every snapshot of its DCP shares: its model fields.
  std::size_t memory_bytes() const {
    return (now_->total.size() + now_->pixels.size()) * sizeof(Rgb);
  }

  // The whole table at this state, as an ILF a new capture would give: entries whose lines
  // meet a light model now are flagged as lights, the others as walls.
  Ilf materialize() const;

 private:
  Rgb entry(std::size_t e, const EntryLine* line) const;  // line: SnapshotBase::line(e), or null
  std::shared_ptr<const SnapshotBase> base_;
  std::shared_ptr<const SnapshotFields> now_;
  std::vector<Light> lights_;
  Rgb max_gain_{1.0f};
};

}  // namespace tilf::ilf
