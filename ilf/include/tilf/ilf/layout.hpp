#pragma once
// Where the ILF table's entries live: the six faces of the capture region, a grid of cells on
// each face, and a grid of outgoing directions per cell (equal-area hemisphere bins around
// the face's outward normal). An entry holds the radiance arriving at its cell centre from
// its outgoing direction, i.e. along the line that leaves the region there.
#include <tilf/render/math.hpp>

#include <array>
#include <cstddef>
#include <optional>
#include <string>

namespace tilf::ilf {

inline constexpr int kFaceCount = 6;  // -X, +X, -Y, +Y, -Z, +Z
std::string face_name(int face);      // "-x", "+x", ...
std::optional<int> face_from_name(const std::string& name);

struct FaceFrame {
  Vec3 origin{0.0f};  // the corner where (u, v) = (0, 0)
  Vec3 u{1, 0, 0};    // unit axes along the face; (u, v, normal) is right-handed
  Vec3 v{0, 1, 0};
  Vec3 normal{0, 0, 1};  // outward
  float u_len = 1.0f, v_len = 1.0f;
};

// Continuous table coordinates of a line leaving the region: face, cell (fu, fv in cells,
// centres at i + 0.5) and direction (fa, fb in bins, centres at a + 0.5).
struct TableCoord {
  int face = 0;
  float fu = 0, fv = 0, fa = 0, fb = 0;
  Vec3 exit{0.0f};  // the point on the face
};

struct Layout {
  Bounds3 region;
  int face_res = 32;  // cells along the region's longest edge
  int dir_res = 16;   // direction bins per side of the hemisphere square
  std::array<glm::ivec2, kFaceCount> cells{};
  std::array<std::size_t, kFaceCount> offset{};  // first entry of each face
  std::size_t entry_count = 0;

  // Validates: a non-empty region, resolutions in [1, 1024].
  static Layout make(const Bounds3& region, int face_res, int dir_res);

  FaceFrame frame(int face) const;
  std::size_t index(int face, int i, int j, int a, int b) const {
    return offset[face] +
           ((static_cast<std::size_t>(j) * cells[face].x + i) * dir_res + b) * dir_res + a;
  }
  std::size_t entries_per_cell() const { return static_cast<std::size_t>(dir_res) * dir_res; }
  // Cells in table order (entries of one cell are contiguous, entries_per_cell() of them).
  struct CellRef {
    int face = 0, i = 0, j = 0;
  };
  std::size_t cell_count() const { return entry_count / entries_per_cell(); }
  CellRef cell(std::size_t index) const {
    const std::size_t first = index * entries_per_cell();
    int face = kFaceCount - 1;
    while (face > 0 && offset[face] > first)
      --face;
    const std::size_t in_face = (first - offset[face]) / entries_per_cell();
    return {face, static_cast<int>(in_face % cells[face].x),
            static_cast<int>(in_face / cells[face].x)};
  }
  Vec3 cell_center(int face, int i, int j) const;
  Vec3 bin_direction(int face, int a, int b) const;  // unit, outward

  // Where the line through origin along dir (unit) leaves the region; origins outside are
  // handled by the line's exit point when the line crosses the box, else by clamping.
  TableCoord locate(const Vec3& origin, const Vec3& dir) const;
  // Continuous direction-bin coordinates (fa, fb) of an outward direction on a face; inward
  // directions clamp to the horizon.
  Vec2 direction_coords(int face, const Vec3& dir) const;

  bool operator==(const Layout& o) const {
    return region.lo == o.region.lo && region.hi == o.region.hi && face_res == o.face_res &&
           dir_res == o.dir_res;
  }
};

}  // namespace tilf::ilf
