#pragma once
// Scene JSON (format documented in docs/scene-format.md). Errors throw SceneError whose
// message begins with the JSON path of the offending field, e.g.
//   "scene.json: lights[1].radius: must be > 0 (got 0)".
#include <tilf/render/scene.hpp>

#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <stdexcept>
#include <string>

namespace tilf {

class SceneError : public std::runtime_error {
 public:
  // An empty field means the document as a whole (e.g. not valid JSON).
  SceneError(const std::string& field, const std::string& message)
      : std::runtime_error(field.empty() ? message : field + ": " + message),
        field_(field),
        message_(message) {}
  // The same error located in a file: what() gains the file name, field() stays the JSON path.
  SceneError(const std::string& file, const std::string& field, const std::string& message)
      : std::runtime_error(file + ": " + SceneError(field, message).what()),
        field_(field),
        message_(message) {}
  const std::string& field() const { return field_; }
  const std::string& message() const { return message_; }  // without file and field

 private:
  std::string field_;
  std::string message_;
};

// Relative paths (OBJ meshes, textures) resolve against base_dir.
Scene parse_scene(const nlohmann::json& json, const std::filesystem::path& base_dir);
Scene load_scene(const std::filesystem::path& path);

// Objects files (parse_objects, load_objects): objects.hpp.

// One camera as in a scene's "cameras" (a perspective or equirect camera object); field is the
// JSON path reported in errors (empty: the document).
Camera parse_camera(const nlohmann::json& json, const std::string& field = "");
Camera load_camera(const std::filesystem::path& path);

}  // namespace tilf
