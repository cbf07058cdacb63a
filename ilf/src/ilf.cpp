#include <tilf/ilf/ilf.hpp>

#include "lookup_kernel.hpp"

namespace tilf::ilf {

Rgb Ilf::lookup(const Vec3& origin, const Vec3& dir, bool include_lights) const {
  if (table.empty()) return Rgb(0.0f);
  return detail::interpolate(
      layout, hits, origin, dir,
      [&](std::size_t e) { return include_lights || hits[e].kind != HitKind::Light; },
      [&](std::size_t e) { return table[e]; });
}

}  // namespace tilf::ilf
