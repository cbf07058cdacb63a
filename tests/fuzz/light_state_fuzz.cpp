// libFuzzer target: light-state JSON (the body of POST /v1/changes, `--state` files) parsed
// and validated against the studio scene (load_light_state -> parse_light_state), then applied
// to a copy of the scene and written back, as the service does with an accepted change.
#include <tilf/render/light_state.hpp>
#include <tilf/render/scene_loader.hpp>

#include <nlohmann/json.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("state.json");
  static const tilf::Scene studio =
      tilf::load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
  try {
    const tilf::LightState state = tilf::load_light_state(file.write(data, size), studio);
    tilf::Scene scene = studio;
    tilf::apply_light_state(scene, state);
    (void)tilf::to_json(tilf::current_light_state(scene)).dump();
  } catch (const std::exception&) {
  }
  return 0;
}
