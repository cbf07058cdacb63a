// Checks and merges on object sets (format: docs/rendering.md).
#include <tilf/render/objects.hpp>
#include <tilf/render/scene_loader.hpp>

#include <algorithm>

#include <tilf/render/json_reader.hpp>

namespace tilf {

namespace {

Bounds3 surface_bounds(const Surface& s) {
  Bounds3 b;
  if (s.is_sphere) {
    b.extend(s.sphere.center - Vec3(s.sphere.radius));
    b.extend(s.sphere.center + Vec3(s.sphere.radius));
    return b;
  }
  for (const auto& t : s.mesh.indices) {
    b.extend(s.mesh.positions[t.x]);
    b.extend(s.mesh.positions[t.y]);
    b.extend(s.mesh.positions[t.z]);
  }
  return b;
}

}  // namespace

void check_objects_inside(const ObjectSet& objects, const Bounds3& region) {
  for (std::size_t i = 0; i < objects.scene.surfaces.size(); ++i) {
    const Surface& s = objects.scene.surfaces[i];
    const Bounds3 b = surface_bounds(s);
    // Lookups are valid only inside the region (free space there): an object reaching out of
    // it would take light that no probe saw from where it is.
    if (b.empty() || !is_finite(b.lo) || !is_finite(b.hi) || !region.contains(b.lo) ||
        !region.contains(b.hi)) {
      json_reader::fail(
          json_reader::field_index("objects", i),
          json_reader::cat("object '", s.name, "' (bounds [", json_reader::format_vec(b.lo), ", ",
                           json_reader::format_vec(b.hi), "]) is not inside the capture region [",
                           json_reader::format_vec(region.lo), ", ",
                           json_reader::format_vec(region.hi), "]"));
    }
  }
}

std::vector<int> catcher_surfaces(const ObjectSet& objects, const Scene& room) {
  std::vector<int> out;
  for (std::size_t i = 0; i < objects.catcher.size(); ++i) {
    const std::string& name = objects.catcher[i];
    int found = -1;
    for (std::size_t k = 0; k < room.surfaces.size(); ++k) {
      if (room.surfaces[k].name == name) found = static_cast<int>(k);
    }
    if (found < 0) {
      std::string known;
      for (const Surface& s : room.surfaces)
        known += (known.empty() ? "" : ", ") + s.name;
      json_reader::fail(
          json_reader::field_index("catcher", i),
          "room '" + room.name + "' has no surface '" + name + "' (has: " + known + ")");
    }
    if (std::find(out.begin(), out.end(), found) == out.end()) out.push_back(found);
  }
  return out;
}

Scene with_objects(Scene room, const ObjectSet& objects) {
  const int offset = static_cast<int>(room.materials.size());
  for (std::size_t m = 0; m < objects.scene.materials.size(); ++m) {
    room.materials.push_back(objects.scene.materials[m]);
    room.material_names.push_back(objects.scene.material_names[m]);
  }
  for (Surface s : objects.scene.surfaces) {
    s.material += offset;
    room.surfaces.push_back(std::move(s));
  }
  for (const auto& [name, camera] : objects.scene.cameras)
    room.cameras.insert_or_assign(name, camera);
  return room;
}

}  // namespace tilf
