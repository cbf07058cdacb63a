#include <tilf/render/render_scene.hpp>

#include <algorithm>
#include <array>
#include <stdexcept>

namespace tilf {
namespace {

// Two triangles spanning a rect light, wound so that their normal is the light's direction.
TriangleMesh rect_emitter(const Light& l) {
  const Vec3 hu = 0.5f * l.width * l.tangent;
  const Vec3 hv = 0.5f * l.height * glm::cross(l.direction, l.tangent);
  TriangleMesh m;
  m.positions = {l.position - hu - hv, l.position + hu - hv, l.position + hu + hv,
                 l.position - hu + hv};
  m.indices = {glm::uvec3(0, 1, 2), glm::uvec3(0, 2, 3)};
  return m;
}

// The unit geometric normal of every triangle, as the right-hand rule of its winding gives it.
std::vector<Vec3> face_normals(const TriangleMesh& m) {
  std::vector<Vec3> normals;
  normals.reserve(m.indices.size());
  for (const glm::uvec3& tri : m.indices) {
    normals.push_back(glm::normalize(glm::cross(m.positions[tri.y] - m.positions[tri.x],
                                                m.positions[tri.z] - m.positions[tri.x])));
  }
  return normals;
}

// Per triangle of a mesh with vertex normals: the unit shading normal where they give the same
// one over the whole triangle, else zero (RenderScene::Geom::flat_normals).
std::vector<Vec3> flat_normals(const TriangleMesh& m, const std::vector<Vec3>& face) {
  std::vector<Vec3> flat(m.indices.size(), Vec3(0.0f));
  for (std::size_t i = 0; i < m.indices.size(); ++i) {
    const glm::uvec3 tri = m.indices[i];
    const Vec3 n = m.normals[tri.x];
    if (n != m.normals[tri.y] || n != m.normals[tri.z]) continue;
    flat[i] = glm::dot(n, n) > 0.0f ? glm::normalize(n) : face[i];
  }
  return flat;
}

}  // namespace

RenderScene::RenderScene(const EmbreeDevice& device, Scene scene)
    : scene_(std::move(scene)), rays_(device) {
  const auto add_ref = [this](std::uint32_t id, const Geom& g) {
    if (id >= geoms_.size()) geoms_.resize(id + 1);
    geoms_[id] = g;
  };
  // The Geoms point into these: sized once, never reallocated.
  face_normals_.resize(scene_.surfaces.size());
  flat_normals_.resize(scene_.surfaces.size());
  for (std::size_t i = 0; i < scene_.surfaces.size(); ++i) {
    const Surface& s = scene_.surfaces[i];
    if (s.material < 0 || static_cast<std::size_t>(s.material) >= scene_.materials.size()) {
      throw std::invalid_argument("surface '" + s.name + "': material index out of range");
    }
    Geom g;
    g.surface = static_cast<int>(i);
    g.material = scene_.materials[s.material].get();
    std::uint32_t id = RTC_INVALID_GEOMETRY_ID;
    if (s.is_sphere) {
      id = rays_.add_spheres(std::span(&s.sphere.center, 1), std::span(&s.sphere.radius, 1));
    } else {
      id = rays_.add_triangles(s.mesh.positions, s.mesh.indices);
      face_normals_[i] = face_normals(s.mesh);
      g.mesh = &s.mesh;
      g.face_normals = face_normals_[i].data();
      // Without vertex normals every triangle shades with its face normal.
      if (s.mesh.normals.empty()) {
        g.flat_normals = g.face_normals;
      } else {
        flat_normals_[i] = flat_normals(s.mesh, face_normals_[i]);
        g.flat_normals = flat_normals_[i].data();
      }
    }
    add_ref(id, g);
  }
  for (std::size_t i = 0; i < scene_.lights.size(); ++i) {
    const Light& l = scene_.lights[i];
    std::uint32_t id = RTC_INVALID_GEOMETRY_ID;
    switch (l.type) {
      case LightType::Point:
        id = rays_.add_spheres(std::span(&l.position, 1), std::span(&l.radius, 1));
        break;
      case LightType::Spot:
        id = rays_.add_disc(l.position, l.radius, l.direction);
        break;
      case LightType::Rect: {
        const TriangleMesh m = rect_emitter(l);
        id = rays_.add_triangles(m.positions, m.indices);
        break;
      }
    }
    Geom g;
    g.light = static_cast<int>(i);
    add_ref(id, g);
  }
  rays_.commit();
  const Bounds3 b = rays_.bounds();
  const float extent = b.empty() ? 1.0f : max_component(b.extent());
  epsilon_ = std::max(1e-5f, 1e-5f * extent);
}

void RenderScene::intersect(std::span<const Ray> rays, std::span<std::optional<Interaction>> out,
                            RayScene::Coherence coherence) const {
  std::array<Hit, 256> hits;
  for (std::size_t start = 0; start < rays.size(); start += hits.size()) {
    const auto chunk = rays.subspan(start, std::min(hits.size(), rays.size() - start));
    rays_.intersect(chunk, hits, coherence);
    for (std::size_t i = 0; i < chunk.size(); ++i) {
      if (hits[i].valid())
        interaction(chunk[i], hits[i], out[start + i].emplace());
      else
        out[start + i].reset();
    }
  }
}

void RenderScene::emitter_interaction(const Geom& g, Interaction& it) const {
  const Light& l = scene_.lights[g.light];
  it.ng = l.type == LightType::Point ? glm::normalize(it.p - l.position) : l.direction;
  it.ns = it.ng;
  it.uv = Vec2(0.0f);
}

void RenderScene::sphere_interaction(const Geom& g, Interaction& it) const {
  const Sphere& sphere = scene_.surfaces[g.surface].sphere;
  // Re-project onto the sphere: the hit distance carries the float error of the ray.
  const Vec3 n = glm::normalize(it.p - sphere.center);
  it.p = sphere.center + sphere.radius * n;
  it.ng = n;
  it.ns = n;
  it.uv = Vec2(0.5f + std::atan2(n.x, -n.z) / (2.0f * kPi),
               std::acos(std::clamp(n.y, -1.0f, 1.0f)) / kPi);
}

void RenderScene::smooth_normal(const Geom& g, const glm::uvec3& tri, float b1, float b2,
                                Interaction& it) const {
  const TriangleMesh& m = *g.mesh;
  const float b0 = 1.0f - b1 - b2;
  const Vec3 n = b0 * m.normals[tri.x] + b1 * m.normals[tri.y] + b2 * m.normals[tri.z];
  it.ns = glm::dot(n, n) > 0.0f ? glm::normalize(n) : it.ng;
}

bool RenderScene::occluded(const Vec3& a, const Vec3& b) const {
  const auto ray = segment(a, b);
  return ray && rays_.occluded(*ray);
}

std::optional<Ray> RenderScene::segment(const Vec3& a, const Vec3& b) const {
  const Vec3 d = b - a;
  const float dist = glm::length(d);
  if (!(dist > 2.0f * epsilon_)) return std::nullopt;
  return Ray{a, d / dist, epsilon_, dist - 2.0f * epsilon_};
}

}  // namespace tilf
