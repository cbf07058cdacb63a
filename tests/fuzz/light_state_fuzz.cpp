// libFuzzer target: light-state JSON (the body of POST /v1/changes, `--state` files, the
// service's checkpoints with their additions and removals) parsed and validated against the
// studio scene (load_light_state -> parse_light_state), then completed, composed, applied to a
// copy of the scene and written back, as the service does with an accepted change; and the
// same bytes as one scene-format light (parse_light: the body of POST /v1/lights).
#include <tilf/render/json_parse.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>

#include <nlohmann/json.hpp>
#include <string_view>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("state.json");
  static const tilf::Scene studio =
      tilf::load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
  try {
    const tilf::LightState state = tilf::load_light_state(file.write(data, size), studio);
    tilf::Scene scene = studio;
    const tilf::LightState completed = tilf::complete(state, scene);
    tilf::apply_light_state(scene, completed);
    (void)tilf::to_json(tilf::compose(completed, tilf::current_light_state(scene))).dump();
  } catch (const std::exception&) {
  }
  try {
    const std::string_view text(reinterpret_cast<const char*>(data), size);
    tilf::Scene scene = studio;
    tilf::LightChange add;
    add.added = tilf::parse_light(tilf::parse_json(text));
    add.id = add.added->id;
    tilf::apply_light_state(scene, tilf::validate_light_state(tilf::LightState{{add}}, studio));
  } catch (const std::exception&) {
  }
  return 0;
}
