#pragma once
// Private to render/src: reading a referenced file whole, and hashing what was read (the scene
// hash covers the scene text and every file it references).
#include <cstdint>
#include <filesystem>
#include <string>
#include <string_view>

namespace tilf::detail {

// The whole file; runtime_error naming it when it cannot be read.
std::string read_file_bytes(const std::filesystem::path& path);

// FNV-1a, 64 bit: a cheap content hash for cache keys, not for security.
class Fnv1a64 {
 public:
  void add(std::string_view bytes);
  std::uint64_t value() const { return hash_; }
  std::string hex() const;  // 16 lowercase hex digits

 private:
  std::uint64_t hash_ = 0xcbf29ce484222325ull;
};

}  // namespace tilf::detail
