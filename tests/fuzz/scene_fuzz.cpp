// libFuzzer target: scene JSON through the scene loader (load_scene), as `tilf scene check`
// and every command taking --scene read it. Refusals (SceneError, std::exception) are expected;
// a sanitizer report, an abort or a hang is a bug.
#include <tilf/render/scene_loader.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("scene.json");
  try {
    const tilf::Scene scene = tilf::load_scene(file.write(data, size));
  } catch (const std::exception&) {
  }
  return 0;
}
