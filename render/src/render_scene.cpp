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

}  // namespace

RenderScene::RenderScene(const EmbreeDevice& device, Scene scene)
    : scene_(std::move(scene)), rays_(device) {
  const auto add_ref = [this](std::uint32_t id, GeomRef ref) {
    if (id >= geoms_.size()) geoms_.resize(id + 1);
    geoms_[id] = ref;
  };
  for (std::size_t i = 0; i < scene_.surfaces.size(); ++i) {
    const Surface& s = scene_.surfaces[i];
    if (s.material < 0 || static_cast<std::size_t>(s.material) >= scene_.materials.size()) {
      throw std::invalid_argument("surface '" + s.name + "': material index out of range");
    }
    std::uint32_t id = RTC_INVALID_GEOMETRY_ID;
    if (s.is_sphere) {
      id = rays_.add_spheres(std::span(&s.sphere.center, 1), std::span(&s.sphere.radius, 1));
      face_normals_.emplace_back();
    } else {
      id = rays_.add_triangles(s.mesh.positions, s.mesh.indices);
      face_normals_.push_back(face_normals(s.mesh));
    }
    add_ref(id, {static_cast<int>(i), -1});
  }
  for (std::size_t i = 0; i < scene_.lights.size(); ++i) {
    const Light& l = scene_.lights[i];
    std::uint32_t id = RTC_INVALID_GEOMETRY_ID;
    switch (l.type) {
      case LightType::Point:
        id = rays_.add_spheres(std::span(&l.position, 1), std::span(&l.radius, 1));
        break;
      case LightType::Spot:
        id = rays_.add_discs(std::span(&l.position, 1), std::span(&l.radius, 1),
                             std::span(&l.direction, 1));
        break;
      case LightType::Rect: {
        const TriangleMesh m = rect_emitter(l);
        id = rays_.add_triangles(m.positions, m.indices);
        break;
      }
    }
    add_ref(id, {-1, static_cast<int>(i)});
  }
  rays_.commit();
  const Bounds3 b = rays_.bounds();
  const float extent = b.empty() ? 1.0f : max_component(b.extent());
  epsilon_ = std::max(1e-5f, 1e-5f * extent);
}

std::optional<Interaction> RenderScene::intersect(const Ray& ray) const {
  const auto hit = rays_.intersect(ray);
  std::optional<Interaction> out;
  if (hit) interaction(ray, *hit, out.emplace());  // filled in place: no copy on the way out
  return out;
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

void RenderScene::interaction(const Ray& ray, const Hit& hit, Interaction& it) const {
  const GeomRef& ref = geoms_[hit.geom_id];
  it.t = hit.t;
  it.p = ray.origin + hit.t * ray.dir;
  it.light = ref.light;
  it.surface = ref.surface;
  if (ref.light >= 0) {
    const Light& l = scene_.lights[ref.light];
    it.ng = l.type == LightType::Point ? glm::normalize(it.p - l.position) : l.direction;
    it.ns = it.ng;
    return;
  }
  const Surface& s = scene_.surfaces[ref.surface];
  it.material = scene_.materials[s.material].get();
  if (s.is_sphere) {
    // Re-project onto the sphere: the hit distance carries the float error of the ray.
    const Vec3 n = glm::normalize(it.p - s.sphere.center);
    it.p = s.sphere.center + s.sphere.radius * n;
    it.ng = n;
    it.ns = n;
    it.uv = Vec2(0.5f + std::atan2(n.x, -n.z) / (2.0f * kPi),
                 std::acos(std::clamp(n.y, -1.0f, 1.0f)) / kPi);
    return;
  }
  const TriangleMesh& m = s.mesh;
  const glm::uvec3 tri = m.indices[hit.prim_id];
  const float b1 = hit.uv.x, b2 = hit.uv.y, b0 = 1.0f - b1 - b2;
  it.p = b0 * m.positions[tri.x] + b1 * m.positions[tri.y] + b2 * m.positions[tri.z];
  it.ng = face_normals_[ref.surface][hit.prim_id];
  it.ns = it.ng;
  if (!m.normals.empty()) {
    const Vec3 n = b0 * m.normals[tri.x] + b1 * m.normals[tri.y] + b2 * m.normals[tri.z];
    if (glm::dot(n, n) > 0.0f) it.ns = glm::normalize(n);
  }
  it.uv = m.uvs.empty() ? Vec2(b1, b2) : b0 * m.uvs[tri.x] + b1 * m.uvs[tri.y] + b2 * m.uvs[tri.z];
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
