// Light models as JSON (light_json.hpp).
#include <tilf/render/json_reader.hpp>
#include <tilf/render/light_json.hpp>

namespace tilf {
namespace {

nlohmann::json vec(const Vec3& v) {
  return {v.x, v.y, v.z};
}

}  // namespace

nlohmann::json light_to_json(const Light& l) {
  return {{"id", l.id},
          {"type", light_type_name(l.type)},
          {"position", vec(l.position)},
          {"direction", vec(l.direction)},
          {"tangent", vec(l.tangent)},
          {"emission", vec(l.emission)},
          {"radius", l.radius},
          {"cone_angle", l.cone_angle},
          {"falloff", l.falloff},
          {"width", l.width},
          {"height", l.height},
          {"two_sided", l.two_sided},
          {"intensity", l.intensity},
          {"color", vec(l.color)},
          {"on", l.on}};
}

// A light model as light_to_json writes it, every number finite and fitting a float: a hostile
// file's 1e300 or NaN is refused naming its field ("lights[0].radius"), never converted.
Light light_from_json(const nlohmann::json& j, const std::string& field) {
  const json_reader::JsonObject o(j, field);
  Light l;
  l.id = o.string("id");
  const std::string type = o.string("type");
  const auto known = light_type_from_name(type);
  if (!known) json_reader::fail(o.field("type"), "unknown light type '" + type + "'");
  l.type = *known;
  l.position = o.vec3("position");
  l.direction = o.vec3("direction");
  l.tangent = o.vec3("tangent");
  l.emission = o.vec3("emission");
  l.radius = o.number("radius");
  l.cone_angle = o.number("cone_angle");
  l.falloff = o.number("falloff");
  l.width = o.number("width");
  l.height = o.number("height");
  l.two_sided = o.boolean("two_sided");
  l.intensity = o.number("intensity");
  l.color = o.vec3("color");
  l.on = o.boolean("on");
  return l;
}

}  // namespace tilf
