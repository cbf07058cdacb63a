#pragma once
// Synthetic objects to render into a captured room (format: docs/rendering.md): surfaces with
// their own materials, the names of the room surfaces that catch their shadows, and optional
// cameras. Plain data; ObjectRenderer renders them lit by an IncidentLight.
#include <tilf/render/scene.hpp>
#include <tilf/render/scene_loader.hpp>  // SceneError

#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <string>
#include <vector>

namespace tilf {

struct ObjectSet {
  // surfaces: the objects (material indices into scene.materials); cameras: the file's own.
  // No lights and no capture region.
  Scene scene;
  std::vector<std::string> catcher;  // names of room surfaces under the objects
};

// Objects JSON: the same materials, shapes and transforms as a scene's surfaces (parsed by the
// scene loader's code), under "objects"; errors as for scenes ("objects[2].sphere.radius").
// Relative OBJ paths resolve against base_dir.
ObjectSet parse_objects(const nlohmann::json& json, const std::filesystem::path& base_dir);
ObjectSet load_objects(const std::filesystem::path& path);

// Throws SceneError at "objects[i]" naming the first object that leaves region.
void check_objects_inside(const ObjectSet& objects, const Bounds3& region);
// Indices into room.surfaces of the catcher names; SceneError at "catcher[i]" for unknown ones.
std::vector<int> catcher_surfaces(const ObjectSet& objects, const Scene& room);
// The room with the objects added (their materials appended): what a reference render of the
// room with the objects in it traces.
Scene with_objects(Scene room, const ObjectSet& objects);

}  // namespace tilf
