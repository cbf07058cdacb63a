#pragma once
// What the render and capture subcommands share: a scene loaded, a light state applied, and
// parsing of the "AxBxC" / "x,y,z" option forms.
#include <tilf/render/scene.hpp>

#include <array>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tilf::cli {

// Loads the scene and, if given, applies the light state file to it.
Scene load_scene_and_state(const std::filesystem::path& scene_path,
                           const std::optional<std::filesystem::path>& state);

// "64x32" -> {64, 32}; count parts separated by 'x', each a positive integer.
std::vector<int> parse_dims(const std::string& text, std::size_t count, const std::string& option);
// "1.5,0.2,-3" -> Vec3, finite.
Vec3 parse_point(const std::string& text, const std::string& option);

}  // namespace tilf::cli
