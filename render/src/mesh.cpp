// Triangle meshes: area, transforms, the inline primitives (quad, box) and OBJ loading.
// Winding convention: triangles are counter-clockwise seen from the side their normal faces,
// i.e. cross(v1 - v0, v2 - v0) points along the normal (Embree's geometric normal order).
#include <array>
#include <map>
#include <stdexcept>
#include <string>
#include <tuple>
#include <utility>

#include <tiny_obj_loader.h>

#include <tilf/render/mesh.hpp>

namespace tilf {

namespace {

Vec3 normalize_or_zero(const Vec3& v) {
  const float len = glm::length(v);
  return len > 0.0f ? v / len : Vec3(0.0f);
}

}  // namespace

float TriangleMesh::area() const {
  // Accumulate in double: room-sized meshes sum many small triangles.
  double sum = 0.0;
  for (const auto& t : indices) {
    const Vec3& a = positions[t.x];
    sum +=
        0.5 * static_cast<double>(glm::length(glm::cross(positions[t.y] - a, positions[t.z] - a)));
  }
  return static_cast<float>(sum);
}

void TriangleMesh::transform(const Mat4& m) {
  for (auto& p : positions)
    p = Vec3(m * glm::vec4(p, 1.0f));
  const Mat3 linear(m);
  const Mat3 normal_matrix = glm::transpose(glm::inverse(linear));
  for (auto& n : normals)
    n = normalize_or_zero(normal_matrix * n);
  // A mirroring transform would turn counter-clockwise triangles clockwise, so the geometric
  // normal would disagree with the shading normals; swapping two indices keeps them together.
  if (glm::determinant(linear) < 0.0f) {
    for (auto& t : indices)
      std::swap(t.y, t.z);
  }
}

TriangleMesh make_quad(float width, float depth) {
  const float hw = 0.5f * width;
  const float hd = 0.5f * depth;
  TriangleMesh mesh;
  // Counter-clockwise seen from +Y: (-x,-z) → (-x,+z) → (+x,+z) → (+x,-z).
  mesh.positions = {{-hw, 0.0f, -hd}, {-hw, 0.0f, hd}, {hw, 0.0f, hd}, {hw, 0.0f, -hd}};
  mesh.normals.assign(4, Vec3(0.0f, 1.0f, 0.0f));
  mesh.uvs = {{0.0f, 0.0f}, {0.0f, 1.0f}, {1.0f, 1.0f}, {1.0f, 0.0f}};
  mesh.indices = {{0, 1, 2}, {0, 2, 3}};
  return mesh;
}

TriangleMesh make_box(const Vec3& lo, const Vec3& hi, bool inward_facing) {
  // Each face: outward normal, and two edge axes (u, v) with cross(u, v) = normal, so the
  // corners lo-face + {0, u, u+v, v} run counter-clockwise seen from outside.
  struct Face {
    Vec3 normal, u, v;
  };
  const Vec3 e = hi - lo;
  const Vec3 ex(e.x, 0.0f, 0.0f), ey(0.0f, e.y, 0.0f), ez(0.0f, 0.0f, e.z);
  // Origin corner of each face, then its u and v edges.
  const std::array<std::pair<Vec3, Face>, 6> faces = {{
      {lo + ex, {{1, 0, 0}, ey, ez}},  // +X
      {lo, {{-1, 0, 0}, ez, ey}},      // -X
      {lo + ey, {{0, 1, 0}, ez, ex}},  // +Y
      {lo, {{0, -1, 0}, ex, ez}},      // -Y
      {lo + ez, {{0, 0, 1}, ex, ey}},  // +Z
      {lo, {{0, 0, -1}, ey, ex}},      // -Z
  }};
  TriangleMesh mesh;
  mesh.positions.reserve(24);
  mesh.normals.reserve(24);
  mesh.uvs.reserve(24);
  mesh.indices.reserve(12);
  for (const auto& [origin, f] : faces) {
    const auto base = static_cast<unsigned>(mesh.positions.size());
    mesh.positions.insert(mesh.positions.end(),
                          {origin, origin + f.u, origin + f.u + f.v, origin + f.v});
    mesh.uvs.insert(mesh.uvs.end(), {{0.0f, 0.0f}, {1.0f, 0.0f}, {1.0f, 1.0f}, {0.0f, 1.0f}});
    const Vec3 n = inward_facing ? -f.normal : f.normal;
    mesh.normals.insert(mesh.normals.end(), 4, n);
    if (inward_facing) {
      mesh.indices.push_back({base, base + 2, base + 1});
      mesh.indices.push_back({base, base + 3, base + 2});
    } else {
      mesh.indices.push_back({base, base + 1, base + 2});
      mesh.indices.push_back({base, base + 2, base + 3});
    }
  }
  return mesh;
}

TriangleMesh load_obj(const std::filesystem::path& path) {
  const std::string name = path.string();
  tinyobj::ObjReaderConfig config;
  config.triangulate = true;
  config.vertex_color = false;
  tinyobj::ObjReader reader;
  if (!reader.ParseFromFile(name, config)) {
    std::string why = reader.Error();
    while (!why.empty() && (why.back() == '\n' || why.back() == '\r'))
      why.pop_back();
    throw std::runtime_error(name + ": cannot load OBJ" + (why.empty() ? "" : ": " + why));
  }
  const tinyobj::attrib_t& attrib = reader.GetAttrib();
  const std::size_t n_positions = attrib.vertices.size() / 3;
  const std::size_t n_normals = attrib.normals.size() / 3;
  const std::size_t n_uvs = attrib.texcoords.size() / 2;

  // Normals and uvs are kept only when every corner has one: a partial set cannot be
  // interpolated across the mesh.
  bool all_normals = true;
  bool all_uvs = true;
  std::size_t n_corners = 0;
  for (const auto& shape : reader.GetShapes()) {
    for (std::size_t f = 0; f < shape.mesh.num_face_vertices.size(); ++f) {
      if (shape.mesh.num_face_vertices[f] != 3) {
        throw std::runtime_error(name + ": face with " +
                                 std::to_string(shape.mesh.num_face_vertices[f]) +
                                 " vertices after triangulation");
      }
    }
    for (const auto& idx : shape.mesh.indices) {
      if (idx.vertex_index < 0 || static_cast<std::size_t>(idx.vertex_index) >= n_positions) {
        throw std::runtime_error(name + ": vertex index out of range");
      }
      all_normals = all_normals && idx.normal_index >= 0 &&
                    static_cast<std::size_t>(idx.normal_index) < n_normals;
      all_uvs = all_uvs && idx.texcoord_index >= 0 &&
                static_cast<std::size_t>(idx.texcoord_index) < n_uvs;
    }
    n_corners += shape.mesh.indices.size();
  }
  if (n_corners == 0) throw std::runtime_error(name + ": OBJ has no faces");

  // OBJ indexes position, normal and uv separately; one mesh vertex per distinct triple.
  TriangleMesh mesh;
  std::map<std::tuple<int, int, int>, unsigned> vertex_of;
  const auto vertex = [&](const tinyobj::index_t& idx) {
    const std::tuple key(idx.vertex_index, all_normals ? idx.normal_index : -1,
                         all_uvs ? idx.texcoord_index : -1);
    const auto [it, inserted] =
        vertex_of.try_emplace(key, static_cast<unsigned>(mesh.positions.size()));
    if (inserted) {
      const auto v = static_cast<std::size_t>(idx.vertex_index);
      mesh.positions.emplace_back(attrib.vertices[3 * v], attrib.vertices[3 * v + 1],
                                  attrib.vertices[3 * v + 2]);
      if (all_normals) {
        const auto n = static_cast<std::size_t>(idx.normal_index);
        mesh.normals.push_back(normalize_or_zero(
            Vec3(attrib.normals[3 * n], attrib.normals[3 * n + 1], attrib.normals[3 * n + 2])));
      }
      if (all_uvs) {
        const auto t = static_cast<std::size_t>(idx.texcoord_index);
        mesh.uvs.emplace_back(attrib.texcoords[2 * t], attrib.texcoords[2 * t + 1]);
      }
    }
    return it->second;
  };
  mesh.indices.reserve(n_corners / 3);
  for (const auto& shape : reader.GetShapes()) {
    const auto& idx = shape.mesh.indices;
    for (std::size_t i = 0; i + 2 < idx.size(); i += 3) {
      const unsigned a = vertex(idx[i]);
      const unsigned b = vertex(idx[i + 1]);
      const unsigned c = vertex(idx[i + 2]);
      mesh.indices.push_back({a, b, c});
    }
  }
  return mesh;
}

}  // namespace tilf
