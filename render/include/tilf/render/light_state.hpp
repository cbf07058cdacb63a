#pragma once
// Light states (DESIGN.md, shared by the CLI and the HTTP API):
//   {"lights": [{"id": "spot", "position": [x,y,z], "direction": [dx,dy,dz],
//                "intensity": 0.5, "color": [1,0.9,0.8], "on": true}]}
// Every field but id is optional; intensity scales the scene's declared emission, color
// multiplies it per channel, position and direction are absolute in the scene frame. A change
// may also add a light (a definition, its id new) or remove one: the service's
// POST /v1/lights and DELETE /v1/lights/{id} (docs/api.md); in JSON "add" holds the model
// (light_json.hpp) and "remove" is true.
#include <tilf/render/scene.hpp>
#include <tilf/render/scene_loader.hpp>  // SceneError

#include <nlohmann/json_fwd.hpp>

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tilf {

struct LightChange {
  std::string id;
  std::optional<Vec3> position;
  std::optional<Vec3> direction;  // normalised on parse
  // With direction: a rect's width edge (⊥ direction, normalised on parse). Without it, a new
  // direction turns the edge by the shortest rotation from the light's previous direction,
  // which depends on that direction: complete() fixes it so changes compose exactly.
  std::optional<Vec3> tangent;
  std::optional<float> intensity;
  std::optional<Rgb> color;
  std::optional<bool> on;
  // The light is gone after this change. Applied first: with `added` too, the light of that id
  // is replaced (what composing a removal with a later addition gives).
  bool removed = false;
  // The light appears with this definition (id equal to `id`), before the fields above apply.
  std::optional<Light> added;
};

struct LightState {
  std::vector<LightChange> lights;
};

// Upper bounds of a light state's numbers (docs/scene-format.md, "Light states").
inline constexpr double kMaxLightIntensity = 1e6;  // the scale of the scene's emission
inline constexpr double kMaxLightColor = 1e3;      // each channel

// A change names a light the scene does not have (field "lights[i].id").
class UnknownLightError : public SceneError {
 public:
  using SceneError::SceneError;
};

// A change adds a light whose id the scene has already (field "lights[i].id").
class LightExistsError : public SceneError {
 public:
  using SceneError::SceneError;
};

// Parses and validates against the scene: unknown ids (UnknownLightError), non-finite numbers,
// negative intensity or colour, numbers above the bounds, an emission (intensity x colour x the
// scene's) beyond float, zero-length directions and unknown fields are errors: SceneError with
// field() the JSON path and a message naming the light, e.g. field "lights[0].direction", message
// "light 'spot': direction has zero length".
// = validate_light_state(read_light_state(json), scene).
LightState parse_light_state(const nlohmann::json& json, const Scene& scene);
// The JSON's structure, types and bounds alone (no scene): ids as given, directions as given.
LightState read_light_state(const nlohmann::json& json);
// The checks of parse_light_state that need the scene or apply to a state built in code (a
// tracker's): ids known and not repeated, numbers finite and bounded, emission finite; returns
// the state with directions normalised and tangents made perpendicular to them. A removal names
// a light the scene has (UnknownLightError) and sets nothing else; an addition names a new id
// (LightExistsError) and its light must emit a finite amount. to_json
// writes every float exactly, so validating read_light_state(to_json(s)) gives what validating
// s does: a change taken typed and the same change replayed from storage agree bit for bit.
LightState validate_light_state(LightState state, const Scene& scene);
// The checks of validate_light_state that need no scene (numbers finite and bounded, directions
// normalised, tangents perpendicular): a stored change, accepted against the lights as they then
// stood, read back as it was accepted.
LightState validate_light_values(LightState state);
LightState load_light_state(const std::filesystem::path& path, const Scene& scene);
// Applies a validated state; unmentioned lights and fields keep their values. Removed lights
// leave the scene, added ones are appended in the state's order.
void apply_light_state(Scene& scene, const LightState& state);
// The change with every new direction's tangent filled in as applying it to `before` would
// derive it: applying the result to any scene orients lights as the change does to `before`.
LightState complete(const LightState& change, const Scene& before);
// One state equal to applying a, then b: later fields replace earlier ones, lights keep
// their order of first mention but for an addition, which goes last (where applying b appends
// it); a light added in a and removed in b is not mentioned at all. Exact (apply_light_state(s,
// compose(a, b)) leaves s as applying a and then b does) when a's directions carry their tangents
// (complete()); a direction of b without one is oriented from a's.
LightState compose(const LightState& a, const LightState& b);
nlohmann::json to_json(const LightState& state);
// The full current state of every light in the scene (no additions: the lights themselves).
LightState current_light_state(const Scene& scene);

}  // namespace tilf
