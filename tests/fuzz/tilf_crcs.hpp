#pragma once
// Shared by the .tilf fuzz targets (tilf, capture_views): every part of a .tilf is CRC-checked,
// so random bytes would almost never get past the CRCs. fix_crcs() sets the input's CRC fields
// to the CRCs of the bytes they cover (where the sizes and offsets fall inside the input), and
// the fuzzer explores the layout, the header JSON and the sections behind them. See
// ilf/include/tilf/ilf/tilf_file.hpp.
#include <cstdint>
#include <cstring>
#include <vector>

#include <zlib.h>

namespace tilf::fuzz {
namespace detail {

template <typename T>
T load(const std::vector<std::uint8_t>& b, std::size_t at) {
  T v{};
  std::memcpy(&v, b.data() + at, sizeof v);
  return v;
}

inline void store_crc(std::vector<std::uint8_t>& b, std::size_t at, std::uint64_t from,
                      std::uint64_t size) {
  if (from > b.size() || size > b.size() - from) return;  // left as the input has it
  const auto crc = static_cast<std::uint32_t>(crc32(0, b.data() + from, static_cast<uInt>(size)));
  std::memcpy(b.data() + at, &crc, sizeof crc);
}

}  // namespace detail

inline void fix_crcs(std::vector<std::uint8_t>& b) {
  using detail::load;
  using detail::store_crc;
  constexpr std::size_t kPreamble = 64, kEntry = 56;
  if (b.size() < kPreamble) return;
  const auto header_length = load<std::uint64_t>(b, 16);
  const auto table = load<std::uint64_t>(b, 24);
  const auto count = load<std::uint32_t>(b, 32);
  store_crc(b, 36, kPreamble, header_length);
  if (table <= b.size() && count <= (b.size() - table) / kEntry) {
    for (std::uint64_t i = 0; i < count; ++i) {
      const std::size_t entry = table + i * kEntry;
      store_crc(b, entry + 48, load<std::uint64_t>(b, entry + 32),
                load<std::uint64_t>(b, entry + 40));
    }
    store_crc(b, 40, table, std::uint64_t{count} * kEntry);
  }
  store_crc(b, 60, 0, 60);
}

}  // namespace tilf::fuzz
