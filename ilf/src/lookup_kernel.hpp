#pragma once
// The ILF's interpolated lookup, shared by the static table (Ilf::lookup) and DCP snapshots,
// which differ only in the value they read for one entry.
#include <tilf/ilf/ilf.hpp>

#include <algorithm>
#include <cmath>

namespace tilf::ilf::detail {

// Linear interpolation taps along one table axis of n samples centred at k + 0.5, clamped at
// the ends.
struct Taps {
  int i0, i1;
  float w1;
};

inline Taps taps(float f, int n) {
  const float x = std::clamp(f - 0.5f, 0.0f, static_cast<float>(n - 1));
  const int i0 = std::min(static_cast<int>(x), n - 1);
  const int i1 = std::min(i0 + 1, n - 1);
  return {i0, i1, x - static_cast<float>(i0)};
}

// Radiance arriving at origin from dir, interpolated between the 16 nearest entries. keep(e)
// says whether entry e takes part (its weight goes to the others otherwise); value(e) reads it.
template <class Keep, class Value>
Rgb interpolate(const Layout& layout, const std::vector<HitRecord>& hits, const Vec3& origin,
                const Vec3& dir, Keep&& keep, Value&& value) {
  if (layout.entry_count == 0 || !is_finite(origin) || !is_finite(dir)) return Rgb(0.0f);
  const TableCoord c = layout.locate(origin, dir);
  const glm::ivec2 cells = layout.cells[c.face];
  const Taps tu = taps(c.fu, cells.x), tv = taps(c.fv, cells.y);

  // Depth correction (as in the Lumigraph): the hit map says where the query line meets the
  // room; each neighbouring cell is then read in the direction from its own centre to that
  // point, so that all four cells look at the same wall point instead of four parallel lines
  // that may land metres apart on a grazing floor.
  const int ci = std::clamp(static_cast<int>(c.fu), 0, cells.x - 1);
  const int cj = std::clamp(static_cast<int>(c.fv), 0, cells.y - 1);
  const int ca = std::clamp(static_cast<int>(c.fa), 0, layout.dir_res - 1);
  const int cb = std::clamp(static_cast<int>(c.fb), 0, layout.dir_res - 1);
  const HitRecord& nh = hits[layout.index(c.face, ci, cj, ca, cb)];
  bool depth = nh.kind != HitKind::None && std::isfinite(nh.distance);
  Vec3 target(0.0f);
  if (depth) {
    const Vec3 wall =
        layout.cell_center(c.face, ci, cj) + nh.distance * layout.bin_direction(c.face, ca, cb);
    const float t = glm::dot(wall - c.exit, dir);
    depth = t > 0.0f;
    target = c.exit + t * dir;
  }

  Rgb sum(0.0f);
  float weight = 0.0f;
  for (int kv = 0; kv < 2; ++kv) {
    const float wv = kv ? tv.w1 : 1.0f - tv.w1;
    for (int ku = 0; ku < 2; ++ku) {
      const float wu = (ku ? tu.w1 : 1.0f - tu.w1) * wv;
      if (wu <= 0.0f) continue;
      const int i = ku ? tu.i1 : tu.i0, j = kv ? tv.i1 : tv.i0;
      Vec2 fd(c.fa, c.fb);
      if (depth)
        fd = layout.direction_coords(c.face,
                                     glm::normalize(target - layout.cell_center(c.face, i, j)));
      const Taps ta = taps(fd.x, layout.dir_res), tb = taps(fd.y, layout.dir_res);
      for (int kb = 0; kb < 2; ++kb) {
        const float wb = (kb ? tb.w1 : 1.0f - tb.w1) * wu;
        for (int ka = 0; ka < 2; ++ka) {
          const float w = (ka ? ta.w1 : 1.0f - ta.w1) * wb;
          if (w <= 0.0f) continue;
          const std::size_t e = layout.index(c.face, i, j, ka ? ta.i1 : ta.i0, kb ? tb.i1 : tb.i0);
          if (!keep(e)) continue;
          sum += w * value(e);
          weight += w;
        }
      }
    }
  }
  return weight > 0.0f ? sum / weight : Rgb(0.0f);
}

}  // namespace tilf::ilf::detail
