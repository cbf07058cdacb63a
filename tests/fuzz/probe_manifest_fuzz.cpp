// libFuzzer target: probe manifests (probes.json) through read_probe_manifest, as
// `tilf ilf build --probes` reads them.
#include <tilf/capture/probe_manifest.hpp>

#include "fuzz_input.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("probes.json");
  try {
    const tilf::capture::ProbeManifest manifest =
        tilf::capture::read_probe_manifest(file.write(data, size));
  } catch (const std::exception&) {
  }
  return 0;
}
