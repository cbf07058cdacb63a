// libFuzzer target: tracking configs (load_tracking_config), as `tilf track --config`,
// `tilf footage synth` and POST /v1/sessions' config read them.
#include <tilf/tracking/tracking_config.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("tracking.json");
  try {
    const tilf::tracking::TrackingConfig config =
        tilf::tracking::load_tracking_config(file.write(data, size));
  } catch (const std::exception&) {
  }
  return 0;
}
