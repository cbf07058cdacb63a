#pragma once
// Small scenes built in code for the analytic tests.
#include <tilf/render/scene.hpp>

namespace tilf::test {

inline Surface quad_surface(const std::string& name, float size, float y, int material) {
  Surface s;
  s.name = name;
  s.mesh = make_quad(size, size);
  for (auto& p : s.mesh.positions)
    p.y += y;
  s.material = material;
  return s;
}

// An infinite-ish diffuse floor (y = 0, 200 m across) of albedo rho, and nothing else.
inline Scene floor_scene(float rho) {
  Scene sc;
  sc.name = "floor";
  sc.materials.push_back(make_lambertian(Rgb(rho)));
  sc.material_names.push_back("floor");
  sc.surfaces.push_back(quad_surface("floor", 200.0f, 0.0f, 0));
  return sc;
}

inline Light point_light(const std::string& id, const Vec3& p, float intensity, float radius) {
  Light l;
  l.id = id;
  l.type = LightType::Point;
  l.position = p;
  l.emission = Rgb(intensity);
  l.radius = radius;
  return l;
}

inline Light rect_light(const std::string& id, const Vec3& p, const Vec3& dir, float size,
                        float radiance) {
  Light l;
  l.id = id;
  l.type = LightType::Rect;
  l.position = p;
  l.direction = dir;
  l.tangent =
      std::abs(dir.x) < 0.9f ? glm::normalize(glm::cross(dir, Vec3(1, 0, 0))) : Vec3(0, 0, 1);
  l.width = l.height = size;
  l.emission = Rgb(radiance);
  return l;
}

}  // namespace tilf::test
