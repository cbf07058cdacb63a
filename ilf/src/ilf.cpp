#include <tilf/ilf/ilf.hpp>

#include "lookup_kernel.hpp"

namespace tilf::ilf {

Rgb Ilf::lookup(const Vec3& origin, const Vec3& dir, bool include_lights) const {
  if (atlas != nullptr) {
    const auto hit = atlas->trace(origin, dir);
    if (include_lights) {
      float nearest = hit ? hit->t : INFINITY;
      const Light* seen = nullptr;
      for (const Light& l : lights) {
        if (!l.on) continue;
        const float t = intersect_emitter(l, Ray{origin, dir});
        if (t < nearest) nearest = t, seen = &l;
      }
      if (seen != nullptr) return light_radiance(*seen, origin + nearest * dir, -dir);
    }
    if (!hit) return atlas->read_distant(dir);
    return atlas->shade(*hit, dir, lights, [&](std::uint64_t t) { return atlas->radiance[t]; });
  }
  if (table.empty()) return Rgb(0.0f);
  return detail::interpolate(
      layout, hits, origin, dir,
      [&](std::size_t e) { return include_lights || hits[e].kind != HitKind::Light; },
      [&](std::size_t e) { return table[e]; });
}

}  // namespace tilf::ilf
