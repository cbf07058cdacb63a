// libFuzzer target: the capture commands' JSON sidecars, a bracket (files and exposure times,
// `tilf probe … --stack DIR`), a camera response (`--response`) and a calibrated fisheye's
// intrinsics (`tilf probe unwrap --intrinsics camera.json`), read from the same bytes.
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/probe_unwrap.hpp>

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
  try {
    (void)tilf::capture::read_fisheye_intrinsics(path);
  } catch (const std::exception&) {
  }
  return 0;
}
