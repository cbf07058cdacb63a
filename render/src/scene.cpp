// Queries on the plain scene model.
#include <algorithm>
#include <utility>

#include <tilf/render/scene.hpp>

namespace tilf {

const Light* Scene::find_light(const std::string& id) const {
  const auto it = std::find_if(lights.begin(), lights.end(),
                               [&](const Light& light) { return light.id == id; });
  return it == lights.end() ? nullptr : &*it;
}

Light* Scene::find_light(const std::string& id) {
  return const_cast<Light*>(std::as_const(*this).find_light(id));
}

std::size_t Scene::triangle_count() const {
  std::size_t n = 0;
  for (const auto& s : surfaces) {
    if (!s.is_sphere) n += s.mesh.triangle_count();
  }
  return n;
}

Bounds3 Scene::bounds() const {
  Bounds3 b;
  for (const auto& s : surfaces) {
    if (s.is_sphere) {
      b.extend(s.sphere.center - Vec3(s.sphere.radius));
      b.extend(s.sphere.center + Vec3(s.sphere.radius));
    } else {
      // Only referenced vertices: a mesh may carry unused ones.
      for (const auto& t : s.mesh.indices) {
        b.extend(s.mesh.positions[t.x]);
        b.extend(s.mesh.positions[t.y]);
        b.extend(s.mesh.positions[t.z]);
      }
    }
  }
  return b;
}

}  // namespace tilf
