#pragma once
// A light model as JSON, every field as stored (floats exactly, the cone in radians, the tangent
// as is): the form of a .tilf file's light models and of a light added on a timeline inside a
// stored light state, read back bit for bit. A scene's own lights use the scene format instead
// (docs/scene-format.md, parse_light in scene_loader.hpp).
#include <tilf/render/light.hpp>

#include <nlohmann/json_fwd.hpp>

#include <string>

namespace tilf {

nlohmann::json light_to_json(const Light& light);
// A light model as light_to_json writes it, every number finite and fitting a float;
// otherwise a FieldError naming the field under `field` ("lights[0].radius").
Light light_from_json(const nlohmann::json& j, const std::string& field = "light");

}  // namespace tilf
