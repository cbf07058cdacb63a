#pragma once
// Scene JSON (format documented in docs/scene-format.md). Errors throw SceneError whose
// message begins with the JSON path of the offending field, e.g.
//   "scene.json: lights[1].radius: must be > 0 (got 0)".
#include <tilf/render/field_error.hpp>
#include <tilf/render/scene.hpp>

#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <string>

namespace tilf {

// Scene errors name the JSON path of the offending field (FieldError, field_error.hpp).
using SceneError = FieldError;

// Relative paths (OBJ meshes, textures) resolve against base_dir.
Scene parse_scene(const nlohmann::json& json, const std::filesystem::path& base_dir);
Scene load_scene(const std::filesystem::path& path);

// Objects files (parse_objects, load_objects): objects.hpp.

// One camera as in a scene's "cameras" (a perspective or equirect camera object); field is the
// JSON path reported in errors (empty: the document).
Camera parse_camera(const nlohmann::json& json, const std::string& field = "");
Camera load_camera(const std::filesystem::path& path);

// One light as in a scene's "lights" (docs/scene-format.md: id, type, position, emission, …),
// with the same checks; field is its JSON path in errors (empty: the document). The checks
// that need the whole scene (unique ids, the capture region kept free) are the caller's.
Light parse_light(const nlohmann::json& json, const std::string& field = "");

}  // namespace tilf
