#pragma once
// Triangle meshes and the inline primitives of the scene format. Spheres stay analytic
// (Embree's sphere geometry) for exact mirror balls and light bulbs.
#include <tilf/render/math.hpp>

#include <filesystem>
#include <vector>

namespace tilf {

struct TriangleMesh {
  std::vector<Vec3> positions;
  std::vector<Vec3> normals;  // per vertex, or empty for flat shading
  std::vector<Vec2> uvs;      // per vertex, or empty
  std::vector<glm::uvec3> indices;

  std::size_t triangle_count() const { return indices.size(); }
  float area() const;
  void transform(const Mat4& m);  // normals by the inverse transpose
};

struct Sphere {
  Vec3 center{0.0f};
  float radius = 1.0f;
};

// A quad centred at the origin in the xz-plane, normal +Y, size w × d.
TriangleMesh make_quad(float width, float depth);
// An axis-aligned box between lo and hi; normals face outwards (inwards when inward_facing,
// for a room seen from inside).
TriangleMesh make_box(const Vec3& lo, const Vec3& hi, bool inward_facing = false);
// Loads an OBJ through tinyobjloader, triangulated, all shapes merged; errors name the file.
TriangleMesh load_obj(const std::filesystem::path& path);

}  // namespace tilf
