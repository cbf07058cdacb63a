// Light-state JSON: parse and validate against a scene, apply, and write back.
#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <string>

#include "file_bytes.hpp"

#include <tilf/render/json_reader.hpp>
#include <tilf/render/light_json.hpp>
#include <tilf/render/light_state.hpp>

namespace tilf {

namespace {

using json_reader::fail;
using json_reader::field_index;
using json_reader::field_key;
using json_reader::json;
using json_reader::JsonObject;

// The double nearest to the shortest decimal that reads back as f, so that 0.1f is written
// as 0.1 rather than 0.10000000149011612 and still parses back to exactly f.
double shortest(float f) {
  char buf[32];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof(buf) - 1, f);
  if (ec != std::errc()) return static_cast<double>(f);
  *end = '\0';
  return std::strtod(buf, nullptr);
}

json to_array(const Vec3& v) {
  return json::array({shortest(v.x), shortest(v.y), shortest(v.z)});
}

std::string known_ids(const Scene& scene) {
  std::string ids;
  for (const auto& l : scene.lights)
    ids += (ids.empty() ? "" : ", ") + l.id;
  return ids.empty() ? "the scene has no lights" : "known: " + ids;
}

// Rotates v by the shortest rotation taking unit a to unit b. When b = -a the rotation axis
// is free; v itself is used (v ⊥ a for a rect tangent), which leaves v unchanged.
Vec3 rotate_between(const Vec3& a, const Vec3& b, const Vec3& v) {
  const Vec3 axis = glm::cross(a, b);
  const float s = glm::length(axis);
  const float c = glm::dot(a, b);
  if (s < 1e-6f) return v;
  const Vec3 k = axis / s;
  return v * c + glm::cross(k, v) * s + k * glm::dot(k, v) * (1.0f - c);
}

// Upper bounds of a light state's numbers (docs/scene-format.md, "Light states"): far beyond
// any real use, yet their product with a scene's emission stays finite in float.
constexpr json_reader::Range kStateIntensity{0.0, false, kMaxLightIntensity, false};
constexpr json_reader::Range kStateColor{0.0, false, kMaxLightColor, false};

// The unit part of t perpendicular to unit d, if t has one.
std::optional<Vec3> perpendicular(const Vec3& t, const Vec3& d) {
  const Vec3 p = t - glm::dot(t, d) * d;
  const float len = glm::length(p);
  if (!(len > 1e-3f * std::max(glm::length(t), 1e-30f)) || !is_finite(p)) return std::nullopt;
  return p / len;
}

// The width edge a light whose direction turns from `from` to `to` ends with.
Vec3 turned_tangent(const Vec3& from, const Vec3& to, const Vec3& tangent) {
  const Vec3 t = rotate_between(from, to, tangent);
  return perpendicular(t, to).value_or(tangent);
}

// One light's fields as JSON gives them: types, structure and bounds, directions as given
// (validate_change normalises them, once, whichever way a change arrives).
LightChange read_change(const JsonObject& l) {
  LightChange change;
  change.id = l.string("id");
  l.allow({"id", "position", "direction", "tangent", "intensity", "color", "on", "remove", "add"},
          "a light state");
  if (l.has("position")) change.position = l.vec3("position");
  if (l.has("direction")) change.direction = l.vec3("direction");
  if (l.has("tangent")) {
    if (!change.direction) fail(l.field("tangent"), "a tangent needs a direction beside it");
    change.tangent = l.vec3("tangent");
  }
  if (l.has("intensity")) change.intensity = l.number("intensity", kStateIntensity);
  if (l.has("color")) change.color = l.rgb("color", kStateColor);
  if (l.has("on")) change.on = json_reader::read_bool(l.at("on"), l.field("on"));
  if (l.has("remove")) change.removed = json_reader::read_bool(l.at("remove"), l.field("remove"));
  if (l.has("add")) {
    change.added = light_from_json(l.at("add"), l.field("add"));
    if (change.added->id != change.id)
      fail(field_key(l.field("add"), "id"), "an added light's id must be the change's");
  }
  return change;
}

void check_vec3(const Vec3& v, const std::string& field, const json_reader::Range& range) {
  for (std::size_t k = 0; k < 3; ++k)
    json_reader::check_number(static_cast<double>(v[static_cast<int>(k)]), field_index(field, k),
                              range);
}

// The values of a change however it was built (JSON read or code): finite and bounded,
// directions normalised and a tangent made perpendicular to its direction.
void validate_change(LightChange& c, const std::string& field) {
  if (c.position) check_vec3(*c.position, field_key(field, "position"), json_reader::kAnyNumber);
  if (c.direction)
    c.direction = json_reader::unit_direction(*c.direction, field_key(field, "direction"));
  if (c.tangent) {
    const std::string tangent = field_key(field, "tangent");
    if (!c.direction) fail(tangent, "a tangent needs a direction beside it");
    c.tangent = perpendicular(json_reader::unit_direction(*c.tangent, tangent), *c.direction);
    if (!c.tangent) fail(tangent, "tangent is parallel to the direction");
  }
  if (c.intensity) {
    json_reader::check_number(static_cast<double>(*c.intensity), field_key(field, "intensity"),
                              kStateIntensity);
  }
  if (c.color) check_vec3(*c.color, field_key(field, "color"), kStateColor);
}

// The light as the change leaves it must emit a finite amount: the scene's emission times
// the state's intensity and colour (what the renderer multiplies), and its power (what it
// picks lights by). Each bound alone does not see a scene whose emission is already huge.
// An added light is judged whole: its emission and size are new.
void check_emission(const Light& declared, const LightChange& change, const std::string& field) {
  if (!change.intensity && !change.color && !change.added) return;
  Light light = declared;
  light.on = true;
  if (change.intensity) light.intensity = *change.intensity;
  if (change.color) light.color = *change.color;
  if (!is_finite(light.emission) || !is_finite(light.color) || !std::isfinite(light.intensity))
    fail(field_key(field, "intensity"), "emission, intensity and colour must be finite");
  const glm::dvec3 product =
      glm::dvec3(light.emission) * static_cast<double>(light.intensity) * glm::dvec3(light.color);
  const double largest = std::max({product.x, product.y, product.z});
  if (largest <= static_cast<double>(std::numeric_limits<float>::max()) &&
      std::isfinite(light_power(light))) {
    return;
  }
  const std::string key = change.intensity || change.added ? "intensity" : "color";
  fail(field_key(field, key), "intensity x color x the scene's emission " +
                                  json_reader::format_vec(declared.emission) + " is too large (" +
                                  json_reader::format_number(largest) + ")");
}

// Every change names a light of the scene (UnknownLightError otherwise).
const Light& known_light(const Scene& scene, const std::string& id, const std::string& field) {
  const Light* light = scene.find_light(id);
  if (light == nullptr) {
    throw UnknownLightError(field_key(field, "id"),
                            "unknown light id '" + id + "' (" + known_ids(scene) + ")");
  }
  return *light;
}

bool sets_fields(const LightChange& c) {
  return c.position || c.direction || c.tangent || c.intensity || c.color || c.on;
}

// The light a change sets fields of: the one it adds, or the scene's.
const Light& declared_light(const Scene& scene, const LightChange& c, const std::string& field) {
  const std::string id_field = field_key(field, "id");
  if (c.removed) known_light(scene, c.id, field);
  if (!c.added) {
    if (c.removed && sets_fields(c)) fail(id_field, "light '" + c.id + "': a removal sets nothing");
    return known_light(scene, c.id, field);
  }
  if (c.added->id != c.id) fail(id_field, "an added light's id must be the change's");
  if (!c.removed && scene.find_light(c.id) != nullptr)
    throw LightExistsError(id_field, "light '" + c.id + "' exists already");
  return *c.added;
}

// Runs one light's checks, naming the light in the message: "lights[3]" alone is hard to
// trace back in a long state.
template <typename Check>
void for_light(const std::string& id, Check&& check) {
  try {
    check();
  } catch (const SceneError& e) {
    throw SceneError(e.field(), "light '" + id + "': " + e.message());
  }
}

}  // namespace

LightState read_light_state(const nlohmann::json& json) {
  const JsonObject root(json, "");
  root.allow({"lights"}, "a light state");
  const auto& list = root.array("lights");
  LightState state;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const JsonObject l(list[i], field_index("lights", i));
    const std::string id = l.string("id");
    for_light(id, [&] { state.lights.push_back(read_change(l)); });
  }
  return state;
}

LightState validate_light_state(LightState state, const Scene& scene) {
  for (std::size_t i = 0; i < state.lights.size(); ++i) {
    LightChange& c = state.lights[i];
    const std::string field = field_index("lights", i);
    const Light& declared = declared_light(scene, c, field);
    for (std::size_t j = 0; j < i; ++j) {
      if (state.lights[j].id == c.id) {
        fail(field_key(field, "id"),
             "light '" + c.id + "' appears twice (also lights[" + std::to_string(j) + "])");
      }
    }
    for_light(c.id, [&] {
      validate_change(c, field);
      check_emission(declared, c, field);
    });
  }
  return state;
}

LightState validate_light_values(LightState state) {
  for (std::size_t i = 0; i < state.lights.size(); ++i) {
    LightChange& c = state.lights[i];
    for_light(c.id, [&] { validate_change(c, field_index("lights", i)); });
  }
  return state;
}

LightState parse_light_state(const nlohmann::json& json, const Scene& scene) {
  return validate_light_state(read_light_state(json), scene);
}

LightState load_light_state(const std::filesystem::path& path, const Scene& scene) {
  const std::string file = path.string();
  try {
    std::string text;
    try {
      text = detail::read_file_bytes(path);
    } catch (const std::runtime_error&) {
      fail("", "cannot read the light state file");
    }
    return parse_light_state(parse_json(text), scene);
  } catch (const SceneError& e) {
    throw SceneError(file, e.field(), e.message());
  }
}

namespace {

// The checks of apply_light_state: every light a change removes or sets is there by then, every
// light it adds is not.
void check_applicable(const Scene& scene, const LightState& state) {
  Scene ids;  // the lights' ids as the changes leave them
  for (const Light& l : scene.lights)
    ids.lights.push_back(Light{l.id});
  for (std::size_t i = 0; i < state.lights.size(); ++i) {
    const LightChange& c = state.lights[i];
    const std::string field = field_index("lights", i);
    if (c.removed || !c.added) known_light(ids, c.id, field);
    if (c.removed) std::erase_if(ids.lights, [&](const Light& l) { return l.id == c.id; });
    if (c.added) {
      if (ids.find_light(c.id) != nullptr)
        throw LightExistsError(field_key(field, "id"), "light '" + c.id + "' exists already");
      ids.lights.push_back(Light{c.id});
    }
    if (c.direction && !(glm::length(*c.direction) > 0.0f && is_finite(*c.direction))) {
      fail(field_key(field, "direction"), "light '" + c.id + "': direction has zero length");
    }
  }
}

}  // namespace

void apply_light_state(Scene& scene, const LightState& state) {
  // Check first, so that a state built in code with a bad change leaves the scene untouched.
  check_applicable(scene, state);
  for (const LightChange& c : state.lights) {
    if (c.removed) std::erase_if(scene.lights, [&](const Light& l) { return l.id == c.id; });
    if (c.added) scene.lights.push_back(*c.added);
    if (c.removed && !c.added) continue;
    Light& light = *scene.find_light(c.id);
    if (c.position) light.position = *c.position;
    if (c.direction) {
      const Vec3 d = glm::normalize(*c.direction);
      // A rect's width edge turns with it and must stay perpendicular to its normal.
      const auto given = c.tangent ? perpendicular(*c.tangent, d) : std::nullopt;
      light.tangent = given ? *given : turned_tangent(light.direction, d, light.tangent);
      light.direction = d;
    }
    if (c.intensity) light.intensity = *c.intensity;
    if (c.color) light.color = *c.color;
    if (c.on) light.on = *c.on;
  }
}

LightState complete(const LightState& change, const Scene& before) {
  LightState out = change;
  for (LightChange& c : out.lights) {
    const Light* light = c.added ? &*c.added : c.removed ? nullptr : before.find_light(c.id);
    // Only a rect's width edge shows, so only a rect's change needs it.
    if (!c.direction || c.tangent || light == nullptr || light->type != LightType::Rect) continue;
    const Vec3 d = glm::normalize(*c.direction);
    c.tangent = turned_tangent(light->direction, d, light->tangent);
  }
  return out;
}

LightState compose(const LightState& a, const LightState& b) {
  LightState out = a;
  for (const LightChange& c : b.lights) {
    auto it = std::find_if(out.lights.begin(), out.lights.end(),
                           [&](const LightChange& x) { return x.id == c.id; });
    if (it == out.lights.end()) {
      out.lights.push_back(c);
      continue;
    }
    if (c.added || c.removed) {
      // Whether the light was there before a: then the composition removes it first.
      const bool there_before = it->removed || !it->added;
      out.lights.erase(it);
      if (c.added) {
        LightChange added = c;
        added.removed = there_before;
        out.lights.push_back(std::move(added));  // last, where applying b appends it
      } else if (there_before) {
        LightChange removal;
        removal.id = c.id;
        removal.removed = true;
        out.lights.push_back(std::move(removal));  // a removal's place does not matter
      }
      continue;
    }
    if (c.position) it->position = c.position;
    if (c.direction) {
      const Vec3 d = glm::normalize(*c.direction);
      std::optional<Vec3> t = c.tangent;
      if (!t && it->direction && it->tangent)
        t = turned_tangent(glm::normalize(*it->direction), d, *it->tangent);
      it->direction = c.direction;
      it->tangent = t;
    }
    if (c.intensity) it->intensity = c.intensity;
    if (c.color) it->color = c.color;
    if (c.on) it->on = c.on;
  }
  return out;
}

nlohmann::json to_json(const LightState& state) {
  json lights = json::array();
  for (const LightChange& c : state.lights) {
    json entry = {{"id", c.id}};
    if (c.position) entry["position"] = to_array(*c.position);
    if (c.direction) entry["direction"] = to_array(*c.direction);
    if (c.tangent) entry["tangent"] = to_array(*c.tangent);
    if (c.intensity) entry["intensity"] = shortest(*c.intensity);
    if (c.color) entry["color"] = to_array(*c.color);
    if (c.on) entry["on"] = *c.on;
    if (c.removed) entry["remove"] = true;
    if (c.added) entry["add"] = light_to_json(*c.added);
    lights.push_back(std::move(entry));
  }
  return json{{"lights", std::move(lights)}};
}

LightState current_light_state(const Scene& scene) {
  LightState state;
  for (const Light& l : scene.lights) {
    // Only a rect's width edge shows; other lights' tangents stay out of the JSON.
    const std::optional<Vec3> tangent =
        l.type == LightType::Rect ? std::optional<Vec3>(l.tangent) : std::nullopt;
    state.lights.push_back({l.id, l.position, l.direction, tangent, l.intensity, l.color, l.on});
  }
  return state;
}

}  // namespace tilf
