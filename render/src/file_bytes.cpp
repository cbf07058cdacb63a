// Whole files and their hash (see file_bytes.hpp).
#include "file_bytes.hpp"

#include <fstream>
#include <iterator>
#include <stdexcept>

namespace tilf::detail {

std::string read_file_bytes(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error(path.string() + ": cannot open file");
  std::string bytes{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  if (in.bad()) throw std::runtime_error(path.string() + ": read error");
  return bytes;
}

void Fnv1a64::add(std::string_view bytes) {
  for (const char c : bytes) {
    hash_ ^= static_cast<unsigned char>(c);
    hash_ *= 0x100000001b3ull;
  }
}

std::string Fnv1a64::hex() const {
  static constexpr char kDigits[] = "0123456789abcdef";
  std::string out(16, '0');
  for (int i = 15, shift = 0; i >= 0; --i, shift += 4) {
    out[static_cast<std::size_t>(i)] = kDigits[(hash_ >> shift) & 0xf];
  }
  return out;
}

}  // namespace tilf::detail
