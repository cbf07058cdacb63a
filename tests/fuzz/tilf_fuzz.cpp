// libFuzzer target: the .tilf reader (TilfFile::open) and the ILF database on it (load_ilf),
// as `tilf serve --ilf` and `tilf ilf info` open them.
// The input's CRCs are fixed up first (tilf_crcs.hpp), so that the fuzzer gets past them.
#include <tilf/ilf/ilf_file.hpp>

#include <vector>

#include "fuzz_input.hpp"
#include "tilf_crcs.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static const tilf::fuzz::InputFile file("ilf.tilf");
  std::vector<std::uint8_t> bytes(data, data + size);
  tilf::fuzz::fix_crcs(bytes);
  try {
    const tilf::ilf::Ilf ilf = tilf::ilf::load_ilf(file.write(bytes.data(), bytes.size()));
  } catch (const std::exception&) {
  }
  return 0;
}
