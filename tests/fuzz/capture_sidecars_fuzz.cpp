// libFuzzer target: the capture commands' JSON sidecars, a bracket (files and exposure times,
// `tilf probe … --stack DIR`) and a camera response (`--response`), read from the same bytes.
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("sidecar.json");
  const auto path = file.write(data, size);
  try {
    (void)tilf::capture::read_bracket_sidecar(path);
  } catch (const std::exception&) {
  }
  try {
    (void)tilf::capture::read_camera_response(path);
  } catch (const std::exception&) {
  }
  return 0;
}
