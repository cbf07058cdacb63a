#include <tilf/ilf/hemisphere_map.hpp>
#include <tilf/ilf/layout.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace tilf::ilf {
namespace {

// Face f: axis f / 2, outward sign (f % 2 ? + : -). The two in-face axes follow cyclically
// (x -> y, z; y -> z, x; z -> x, y), swapped on negative faces so (u, v, n) stays right-handed.
struct FaceAxes {
  int axis, u_axis, v_axis;
  float sign;
};

FaceAxes axes_of(int face) {
  const int axis = face / 2;
  const bool positive = face % 2 == 1;
  int ua = (axis + 1) % 3, va = (axis + 2) % 3;
  if (!positive) std::swap(ua, va);
  return {axis, ua, va, positive ? 1.0f : -1.0f};
}

}  // namespace

std::string face_name(int face) {
  static constexpr const char* kNames[kFaceCount] = {"-x", "+x", "-y", "+y", "-z", "+z"};
  return face >= 0 && face < kFaceCount ? kNames[face] : "?";
}

std::optional<int> face_from_name(const std::string& name) {
  for (int f = 0; f < kFaceCount; ++f) {
    if (face_name(f) == name) return f;
  }
  return std::nullopt;
}

Layout Layout::make(const Bounds3& region, int face_res, int dir_res) {
  if (region.empty() || !is_finite(region.lo) || !is_finite(region.hi) ||
      glm::any(glm::lessThanEqual(region.extent(), Vec3(0.0f)))) {
    throw std::invalid_argument(
        "ILF layout: the capture region must be a finite box of positive volume");
  }
  if (face_res < 1 || face_res > 1024)
    throw std::invalid_argument("ILF layout: face resolution must be in [1, 1024]");
  if (dir_res < 1 || dir_res > 1024)
    throw std::invalid_argument("ILF layout: direction resolution must be in [1, 1024]");
  Layout l;
  l.region = region;
  l.face_res = face_res;
  l.dir_res = dir_res;
  const Vec3 ext = region.extent();
  const float longest = max_component(ext);
  std::size_t offset = 0;
  for (int f = 0; f < kFaceCount; ++f) {
    const FaceAxes a = axes_of(f);
    const auto cells_along = [&](int axis) {
      return std::max(1, static_cast<int>(std::lround(face_res * ext[axis] / longest)));
    };
    l.cells[f] = glm::ivec2(cells_along(a.u_axis), cells_along(a.v_axis));
    l.offset[f] = offset;
    offset += static_cast<std::size_t>(l.cells[f].x) * l.cells[f].y * l.entries_per_cell();
  }
  l.entry_count = offset;
  return l;
}

FaceFrame Layout::frame(int face) const {
  const FaceAxes a = axes_of(face);
  FaceFrame fr;
  fr.origin = region.lo;
  if (a.sign > 0.0f) fr.origin[a.axis] = region.hi[a.axis];
  fr.u = Vec3(0.0f);
  fr.u[a.u_axis] = 1.0f;
  fr.v = Vec3(0.0f);
  fr.v[a.v_axis] = 1.0f;
  fr.normal = Vec3(0.0f);
  fr.normal[a.axis] = a.sign;
  fr.u_len = region.extent()[a.u_axis];
  fr.v_len = region.extent()[a.v_axis];
  return fr;
}

Vec3 Layout::cell_center(int face, int i, int j) const {
  const FaceFrame fr = frame(face);
  return fr.origin + fr.u * (fr.u_len * (i + 0.5f) / cells[face].x) +
         fr.v * (fr.v_len * (j + 0.5f) / cells[face].y);
}

Vec3 Layout::bin_direction(int face, int a, int b) const {
  const FaceFrame fr = frame(face);
  const Vec3 local = square_to_hemisphere(Vec2((a + 0.5f) / dir_res, (b + 0.5f) / dir_res));
  return glm::normalize(local.x * fr.u + local.y * fr.v + local.z * fr.normal);
}

TableCoord Layout::locate(const Vec3& origin_in, const Vec3& dir) const {
  // Slab test on the whole line: the exit is the smallest far-plane distance.
  const auto exit_of = [&](const Vec3& o, float& t_enter, float& t_exit, int& face) {
    t_enter = -INFINITY;
    t_exit = INFINITY;
    face = 0;
    for (int k = 0; k < 3; ++k) {
      if (dir[k] == 0.0f) {
        if (o[k] < region.lo[k] || o[k] > region.hi[k]) t_enter = INFINITY;
        continue;
      }
      const float inv = 1.0f / dir[k];
      const float t0 = (region.lo[k] - o[k]) * inv, t1 = (region.hi[k] - o[k]) * inv;
      t_enter = std::max(t_enter, std::min(t0, t1));
      const float far = std::max(t0, t1);
      if (far < t_exit) {
        t_exit = far;
        face = 2 * k + (dir[k] > 0.0f ? 1 : 0);
      }
    }
  };
  Vec3 origin = origin_in;
  float t_enter, t_exit;
  int face;
  exit_of(origin, t_enter, t_exit, face);
  if (!(t_enter <= t_exit) || !std::isfinite(t_exit)) {
    origin = glm::clamp(origin_in, region.lo, region.hi);
    exit_of(origin, t_enter, t_exit, face);
  }
  const Vec3 p = origin + std::max(0.0f, t_exit) * dir;
  const FaceFrame fr = frame(face);
  TableCoord c;
  c.face = face;
  c.fu = std::clamp(glm::dot(p - fr.origin, fr.u) / fr.u_len, 0.0f, 1.0f) * cells[face].x;
  c.fv = std::clamp(glm::dot(p - fr.origin, fr.v) / fr.v_len, 0.0f, 1.0f) * cells[face].y;
  const Vec2 d = direction_coords(face, dir);
  c.fa = d.x;
  c.fb = d.y;
  c.exit = p;
  return c;
}

Vec2 Layout::direction_coords(int face, const Vec3& dir) const {
  const FaceFrame fr = frame(face);
  const Vec2 s = hemisphere_to_square(
      Vec3(glm::dot(dir, fr.u), glm::dot(dir, fr.v), glm::dot(dir, fr.normal)));
  return s * static_cast<float>(dir_res);
}

}  // namespace tilf::ilf
