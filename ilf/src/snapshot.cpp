#include <tilf/ilf/snapshot.hpp>

#include <tbb/parallel_for.h>
#include <algorithm>

#include "lookup_kernel.hpp"

namespace tilf::ilf {
namespace {

// The light model the line from x along dir meets before max_t, or -1.
int first_light(const std::vector<Light>& lights, const Vec3& x, const Vec3& dir, float max_t,
                float* t_out) {
  int best = -1;
  float nearest = max_t;
  for (std::size_t i = 0; i < lights.size(); ++i) {
    if (!lights[i].on) continue;
    const float t = intersect_emitter(lights[i], Ray{x, dir});
    if (t < nearest) nearest = t, best = static_cast<int>(i);
  }
  if (t_out != nullptr) *t_out = nearest;
  return best;
}

// An entry's captured value and the model then (under the capture state) and now.
struct Sharpened {
  Rgb captured, then, now;
};

// An atlas texel fused from probe views holds the wall blurred over their footprints
// (decimetres where the probes see it at a grazing angle), and the model through the same
// views blurs it alike. Where that blurred model explains the captured value (luminance within
// kAgreement of each other), the texel is read at its own point: the captured value times the
// model's ratio there (own point over views, at most kMaxRatio either way), and the model at
// the own point then and now. The capture keeps its calibration and texture; the model gives
// only the shape of the light within the footprint. Elsewhere (near lamps, whose fitted shape
// the model gets wrong; unexplained texture) the blurred capture stands.
void sharpen(const SnapshotBase& base, const SnapshotFields& now, std::size_t e, Sharpened& m) {
  constexpr float kAgreement = 0.3f, kMaxRatio = 4.0f;
  if (base.views == nullptr) return;
  const Rgb* then_own = base.views->own_point(base.at_capture.pixels, e);
  const Rgb* now_own = base.views->own_point(now.pixels, e);
  if (then_own == nullptr || now_own == nullptr) return;
  const float model = luminance(m.then), captured = luminance(m.captured);
  if (!(model > 0.0f) || !(std::abs(captured - model) <= kAgreement * std::max(model, captured)))
    return;
  for (int c = 0; c < 3; ++c) {
    if (m.then[c] > 0.0f)
      m.captured[c] *= std::clamp((*then_own)[c] / m.then[c], 1.0f / kMaxRatio, kMaxRatio);
  }
  m.then = *then_own;
  m.now = *now_own;
}

}  // namespace

Snapshot::Snapshot(std::shared_ptr<const SnapshotBase> base,
                   std::shared_ptr<const SnapshotFields> now, std::vector<Light> lights,
                   Rgb max_gain)
    : base_(std::move(base)),
      now_(std::move(now)),
      lights_(std::move(lights)),
      max_gain_(glm::max(max_gain, Rgb(1.0f))) {}

Rgb Snapshot::model(std::size_t e) const {
  return base_->model(*now_, e);
}

Rgb Snapshot::entry(std::size_t e, const EntryLine* line) const {
  const Ilf& ilf = *base_->ilf;
  const EntryLinks& links = base_->links;
  const Rgb captured_entry = ilf.sample(e);
  if (!links.has_links(e)) return captured_entry;  // the line leaves the room: nothing changes
  // The model then and now, as the capture saw it.
  const auto [then, now] = base_->models(base_->at_capture, *now_, e, line);
  // A value the capture filled in over a lamp holds no texture to keep: the model alone (it
  // measured 5 % nearer a new capture than the fill corrected by the model's change).
  if (ilf.estimated_sample(e)) return is_finite(now) ? glm::max(now, Rgb(0.0f)) : Rgb(0.0f);
  Sharpened m{captured_entry, then, now};
  sharpen(*base_, *now_, e, m);
  // entry·a + (now - a·then): the captured entry scaled by the model's change a where the
  // model explains it (exact for any pure rescaling of the lights, and it keeps the captured
  // texture), plus the part of the change that scaling cannot give (light arriving where
  // there was little). a is capped at the largest brightening of any light: a region that a
  // moved light newly reaches gets the predicted radiance added, not the capture's glow
  // (blur of the old pool, noise) multiplied.
  Rgb out;
  for (int c = 0; c < 3; ++c) {
    const float a = m.then[c] > 0.0f ? std::min(m.now[c] / m.then[c], max_gain_[c]) : 1.0f;
    const float v = m.captured[c] * a + (m.now[c] - a * m.then[c]);
    out[c] = std::isfinite(v) ? std::max(v, 0.0f) : 0.0f;
  }
  return out;
}

Rgb Snapshot::lookup(const Vec3& origin, const Vec3& dir, bool include_lights) const {
  const Ilf& ilf = *base_->ilf;
  if (ilf.atlas != nullptr) {
    const auto hit = ilf.atlas->trace(origin, dir);
    if (include_lights) {
      float t = INFINITY;
      const int l = first_light(lights_, origin, dir, hit ? hit->t : INFINITY, &t);
      if (l >= 0) return light_radiance(lights_[l], origin + t * dir, -dir);
    }
    if (!hit) return ilf.atlas->read_distant(dir);
    return ilf.atlas->shade(*hit, dir, lights_, [&](std::uint64_t t) { return entry(t); });
  }
  if (ilf.table.empty()) return Rgb(0.0f);
  if (include_lights && is_finite(origin) && is_finite(dir)) {
    float t = INFINITY;
    const int l = first_light(lights_, origin, dir, INFINITY, &t);
    if (l >= 0) return light_radiance(lights_[l], origin + t * dir, -dir);
  }
  // Every entry is background here: the captured lamps were painted out of the table and
  // linked to the walls behind them.
  return detail::interpolate(
      ilf.layout, ilf.hits, origin, dir, [](std::size_t) { return true; },
      [&](std::size_t e) { return entry(e); });
}

Ilf Snapshot::materialize() const {
  const Ilf& src = *base_->ilf;
  const EntryLinks& links = base_->links;
  Ilf out;
  out.layout = src.layout;
  out.lights = lights_;
  out.scene_hash = src.scene_hash;
  out.scene_path = src.scene_path;
  out.capture = src.capture;
  out.provenance = src.provenance;
  if (src.atlas != nullptr) {
    std::vector<Rgb> radiance(src.atlas->texel_count());
    tbb::parallel_for(std::size_t{0}, radiance.size(), [&](std::size_t t) {
      if (src.atlas->flags[t] & kTexelRead) radiance[t] = entry(t);
    });
    out.atlas = std::make_shared<const SurfaceAtlas>(src.atlas->with_radiance(std::move(radiance)));
    return out;
  }
  out.table.resize(src.table.size());
  out.hits = src.hits;
  tbb::parallel_for(std::size_t{0}, src.layout.cell_count(), [&](std::size_t cell) {
    const auto [face, i, j] = src.layout.cell(cell);
    const Vec3 x = src.layout.cell_center(face, i, j);
    for (int b = 0; b < src.layout.dir_res; ++b) {
      for (int a = 0; a < src.layout.dir_res; ++a) {
        const std::size_t e = src.layout.index(face, i, j, a, b);
        const HitRecord wall = base_->wall(e);
        const Vec3 dir = src.layout.bin_direction(face, a, b);
        const EntryLine line{x + wall.distance * dir, dir};
        out.table[e] = entry(e, &line);
        if (!links.has_links(e)) continue;
        HitRecord& h = out.hits[e];
        float t = INFINITY;
        const int l = first_light(lights_, x, line.dir, wall.distance, &t);
        h = l >= 0 ? HitRecord{t, -1, static_cast<std::int16_t>(l), HitKind::Light, 0} : wall;
      }
    }
  });
  return out;
}

}  // namespace tilf::ilf
