#include <filesystem>
#include <fstream>
#include <map>
#include <stdexcept>
#include <string>

#include <gtest/gtest.h>

#include <glm/gtc/matrix_transform.hpp>
#include "test_support.hpp"

#include <tilf/render/mesh.hpp>

namespace tilf {
namespace {

using test::face_normal;
using test::temp_path;
using test::write_file;

Vec3 centroid(const TriangleMesh& m, const glm::uvec3& t) {
  return (m.positions[t.x] + m.positions[t.y] + m.positions[t.z]) / 3.0f;
}

void expect_near(const Vec3& a, const Vec3& b, float tol = 1e-5f) {
  EXPECT_NEAR(a.x, b.x, tol);
  EXPECT_NEAR(a.y, b.y, tol);
  EXPECT_NEAR(a.z, b.z, tol);
}

// Winding and stored normals agree for every triangle.
void expect_consistent_normals(const TriangleMesh& m) {
  ASSERT_EQ(m.normals.size(), m.positions.size());
  for (const auto& t : m.indices) {
    const Vec3 n = face_normal(m, t);
    for (const unsigned v : {t.x, t.y, t.z}) {
      EXPECT_GT(glm::dot(n, m.normals[v]), 0.999f) << "vertex " << v;
    }
  }
}

TEST(Mesh, AreaOfKnownTriangles) {
  TriangleMesh m;
  m.positions = {{0, 0, 0}, {3, 0, 0}, {0, 4, 0}, {0, 0, 5}};
  m.indices = {{0, 1, 2}};
  EXPECT_FLOAT_EQ(m.area(), 6.0f);
  m.indices.push_back({0, 1, 3});  // 3 × 5 / 2
  EXPECT_FLOAT_EQ(m.area(), 13.5f);
  EXPECT_EQ(m.triangle_count(), 2u);
}

TEST(Mesh, QuadIsCentredInXzFacingUp) {
  const TriangleMesh q = make_quad(2.0f, 3.0f);
  EXPECT_EQ(q.triangle_count(), 2u);
  EXPECT_FLOAT_EQ(q.area(), 6.0f);
  ASSERT_EQ(q.uvs.size(), q.positions.size());
  for (const auto& p : q.positions) {
    EXPECT_FLOAT_EQ(p.y, 0.0f);
    EXPECT_FLOAT_EQ(std::abs(p.x), 1.0f);
    EXPECT_FLOAT_EQ(std::abs(p.z), 1.5f);
  }
  for (const auto& t : q.indices)
    expect_near(face_normal(q, t), Vec3(0, 1, 0));
  expect_consistent_normals(q);
}

TEST(Mesh, BoxOutwardHasFlatFacesFacingOut) {
  const Vec3 lo(-1, 0, 2), hi(1, 3, 6);  // 2 × 3 × 4
  const TriangleMesh b = make_box(lo, hi);
  EXPECT_EQ(b.positions.size(), 24u);
  EXPECT_EQ(b.normals.size(), 24u);
  EXPECT_EQ(b.uvs.size(), 24u);
  EXPECT_EQ(b.triangle_count(), 12u);
  EXPECT_FLOAT_EQ(b.area(), 2.0f * (2 * 3 + 3 * 4 + 2 * 4));
  expect_consistent_normals(b);
  const Vec3 center = 0.5f * (lo + hi);
  std::map<std::tuple<int, int, int>, int> per_axis;
  for (const auto& t : b.indices) {
    const Vec3 n = face_normal(b, t);
    EXPECT_GT(glm::dot(n, centroid(b, t) - center), 0.0f);
    ++per_axis[{static_cast<int>(std::round(n.x)), static_cast<int>(std::round(n.y)),
                static_cast<int>(std::round(n.z))}];
  }
  // Two triangles on each of the six axis directions.
  ASSERT_EQ(per_axis.size(), 6u);
  for (const auto& [axis, count] : per_axis)
    EXPECT_EQ(count, 2);
  for (const auto& p : b.positions) {
    EXPECT_TRUE(p.x == lo.x || p.x == hi.x);
    EXPECT_TRUE(p.y == lo.y || p.y == hi.y);
    EXPECT_TRUE(p.z == lo.z || p.z == hi.z);
  }
  for (const auto& uv : b.uvs) {
    EXPECT_TRUE(uv.x == 0.0f || uv.x == 1.0f);
    EXPECT_TRUE(uv.y == 0.0f || uv.y == 1.0f);
  }
}

TEST(Mesh, BoxInwardFacesTheInside) {
  const Vec3 lo(-7, 0, -7), hi(7, 6, 7);
  const TriangleMesh b = make_box(lo, hi, true);
  EXPECT_EQ(b.positions.size(), 24u);
  EXPECT_EQ(b.triangle_count(), 12u);
  EXPECT_FLOAT_EQ(b.area(), 2.0f * (14 * 6 + 6 * 14 + 14 * 14));
  expect_consistent_normals(b);
  const Vec3 center = 0.5f * (lo + hi);
  for (const auto& t : b.indices) {
    EXPECT_LT(glm::dot(face_normal(b, t), centroid(b, t) - center), 0.0f);
  }
  // The floor (y = 0) faces up.
  int floor_triangles = 0;
  for (const auto& t : b.indices) {
    if (centroid(b, t).y == 0.0f) {
      ++floor_triangles;
      expect_near(face_normal(b, t), Vec3(0, 1, 0));
    }
  }
  EXPECT_EQ(floor_triangles, 2);
}

TEST(Mesh, TransformMovesPointsAndNormalsByInverseTranspose) {
  // One triangle in the plane x + y = 1, normal (1, 1, 0)/√2.
  TriangleMesh m;
  m.positions = {{1, 0, 0}, {0, 1, 0}, {1, 0, 1}};
  m.indices = {{0, 1, 2}};
  const Vec3 n0 = glm::normalize(Vec3(1, 1, 0));
  m.normals.assign(3, n0);
  ASSERT_GT(glm::dot(face_normal(m, m.indices[0]), n0), 0.999f);
  // Stretch x by 2: the plane becomes x/2 + y = 1, normal ∝ (0.5, 1, 0) — not M · n.
  const Mat4 stretch =
      glm::translate(Mat4(1.0f), Vec3(0, 0, 10)) * glm::scale(Mat4(1.0f), Vec3(2, 1, 1));
  m.transform(stretch);
  expect_near(m.positions[0], Vec3(2, 0, 10));
  expect_near(m.positions[2], Vec3(2, 0, 11));
  for (const auto& n : m.normals)
    expect_near(n, glm::normalize(Vec3(0.5f, 1.0f, 0.0f)));
  expect_consistent_normals(m);
}

TEST(Mesh, TransformRotatesAndMirrorsConsistently) {
  TriangleMesh b = make_box(Vec3(0), Vec3(2, 1, 1));
  b.transform(glm::rotate(Mat4(1.0f), glm::radians(90.0f), Vec3(0, 1, 0)));
  expect_consistent_normals(b);
  EXPECT_NEAR(b.area(), 2.0f * (2 + 1 + 2), 1e-5f);
  // A mirror keeps triangles facing out of the (mirrored) box.
  TriangleMesh mirrored = make_box(Vec3(0), Vec3(1));
  mirrored.transform(glm::scale(Mat4(1.0f), Vec3(-1, 1, 1)));
  expect_consistent_normals(mirrored);
  for (const auto& t : mirrored.indices) {
    EXPECT_GT(glm::dot(face_normal(mirrored, t), centroid(mirrored, t) - Vec3(-0.5f, 0.5f, 0.5f)),
              0.0f);
  }
}

TEST(Mesh, ObjQuadWithNormalsAndUvsIsTriangulated) {
  const auto path = temp_path("quad.obj");
  write_file(path,
             "# unit quad in the xz-plane\n"
             "v 0 0 0\nv 0 0 1\nv 1 0 1\nv 1 0 0\n"
             "vt 0 0\nvt 0 1\nvt 1 1\nvt 1 0\n"
             "vn 0 1 0\n"
             "f 1/1/1 2/2/1 3/3/1 4/4/1\n");
  const TriangleMesh m = load_obj(path);
  EXPECT_EQ(m.triangle_count(), 2u);
  EXPECT_EQ(m.positions.size(), 4u);
  ASSERT_EQ(m.normals.size(), 4u);
  ASSERT_EQ(m.uvs.size(), 4u);
  EXPECT_FLOAT_EQ(m.area(), 1.0f);
  for (const auto& n : m.normals)
    expect_near(n, Vec3(0, 1, 0));
  for (const auto& t : m.indices)
    expect_near(face_normal(m, t), Vec3(0, 1, 0));
  // uv follows its position: (x, z) here.
  for (std::size_t i = 0; i < m.positions.size(); ++i) {
    EXPECT_FLOAT_EQ(m.uvs[i].x, m.positions[i].x);
    EXPECT_FLOAT_EQ(m.uvs[i].y, m.positions[i].z);
  }
}

TEST(Mesh, ObjShapesAreMergedAndNormalsOptional) {
  const auto path = temp_path("two_shapes.obj");
  write_file(path,
             "o first\n"
             "v 0 0 0\nv 1 0 0\nv 0 1 0\n"
             "f 1 2 3\n"
             "o second\n"
             "v 0 0 2\nv 2 0 2\nv 0 2 2\n"
             "f -3 -2 -1\n");  // relative indices
  const TriangleMesh m = load_obj(path);
  EXPECT_EQ(m.triangle_count(), 2u);
  EXPECT_TRUE(m.normals.empty());
  EXPECT_TRUE(m.uvs.empty());
  EXPECT_FLOAT_EQ(m.area(), 0.5f + 2.0f);
  expect_near(m.positions[m.indices[1].x], Vec3(0, 0, 2));
}

TEST(Mesh, ObjErrorsNameTheFile) {
  for (const std::string name : {"no-such-file.obj", "empty.obj"}) {
    const auto path = temp_path(name);
    if (name == "empty.obj") write_file(path, "# nothing but a comment\nv 0 0 0\n");
    try {
      load_obj(path);
      FAIL() << name << ": no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_NE(std::string(e.what()).find(name), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace tilf
