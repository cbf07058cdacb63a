#pragma once
// What the render and capture subcommands share: a scene loaded, a light state applied, and
// parsing of the "AxBxC" / "x,y,z" option forms.
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/scene.hpp>

#include <array>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

namespace tilf::cli {

// Loads the scene and, if given, applies the light state file to it.
Scene load_scene_and_state(const std::filesystem::path& scene_path,
                           const std::optional<std::filesystem::path>& state);

// An ILF file and the room it was captured in: scene_override if given, else the scene its
// provenance records (an error naming --scene if none). Warns when the scene's hash differs.
struct CapturedRoom {
  std::shared_ptr<const ilf::Ilf> ilf;
  Scene room;
  std::filesystem::path scene_path;
};
CapturedRoom load_captured_room(const std::string& ilf_path, const std::string& scene_override);

// A JSON file (an error naming the path when it cannot be read or parsed).
nlohmann::json read_json_file(const std::filesystem::path& path);

// "64x32" -> {64, 32}; count parts separated by 'x', each a positive integer.
std::vector<int> parse_dims(const std::string& text, std::size_t count, const std::string& option);
// "1.5,0.2,-3" -> Vec3, finite.
Vec3 parse_point(const std::string& text, const std::string& option);

}  // namespace tilf::cli
