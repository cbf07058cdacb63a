#pragma once
// The scene model: surfaces (meshes and analytic spheres) with materials, lights, named
// cameras and the capture region. Plain data; RenderScene compiles it for ray tracing.
#include <tilf/render/camera.hpp>
#include <tilf/render/light.hpp>
#include <tilf/render/material.hpp>
#include <tilf/render/mesh.hpp>

#include <map>
#include <string>
#include <vector>

namespace tilf {

struct Surface {
  std::string name;
  TriangleMesh mesh;  // used when !is_sphere
  Sphere sphere;      // used when is_sphere
  bool is_sphere = false;
  int material = 0;  // index into Scene::materials
};

struct Scene {
  std::string name;
  std::vector<Surface> surfaces;
  std::vector<MaterialPtr> materials;
  std::vector<std::string> material_names;  // parallel to materials
  std::vector<Light> lights;
  std::map<std::string, Camera> cameras;
  Bounds3 capture_region;
  std::string source_hash;  // hash of the scene file's bytes (and the files it references)

  const Light* find_light(const std::string& id) const;
  Light* find_light(const std::string& id);
  std::size_t triangle_count() const;
  Bounds3 bounds() const;  // of the surfaces
};

}  // namespace tilf
