// libFuzzer target: objects JSON (load_objects), then what `tilf serve --objects` and
// `tilf render ilf` do with an accepted file against a room: the region check and the catcher
// names.
#include <tilf/render/objects.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("objects.json");
  static const tilf::Scene room =
      tilf::load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
  try {
    const tilf::ObjectSet objects = tilf::load_objects(file.write(data, size));
    tilf::catcher_surfaces(objects, room);
    tilf::check_objects_inside(objects, room.capture_region);
  } catch (const std::exception&) {
  }
  return 0;
}
