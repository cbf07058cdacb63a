#pragma once
// Private to render/src: reading validated values out of scene and light-state JSON. Every
// reader knows the JSON path of what it reads, so each error is a SceneError naming the exact
// field ("lights[1].radius", "materials.wall.albedo[2]").
#include <cstdint>
#include <filesystem>
#include <initializer_list>
#include <limits>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include <tilf/render/json_parse.hpp>  // parse_json: the parser for all JSON text
#include <tilf/render/math.hpp>
#include <tilf/render/scene_loader.hpp>

namespace tilf::detail {

using nlohmann::json;

std::string field_key(const std::string& parent, std::string_view key);  // parent.key
std::string field_index(const std::string& parent, std::size_t i);       // parent[i]

[[noreturn]] void fail(const std::string& field, const std::string& message);

// Concatenates strings, views and literals. Also sidesteps GCC 12's false -Wrestrict on
// "literal" + std::string&& (GCC bug 105329).
template <typename... Parts>
std::string cat(const Parts&... parts) {
  std::string out;
  (out += ... += parts);
  return out;
}

std::string format_number(double v);
std::string format_vec(const Vec3& v);  // "[x, y, z]"

// Allowed interval of a number; open ends exclude the bound.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  bool lo_open = false;
  double hi = std::numeric_limits<double>::infinity();
  bool hi_open = false;

  bool contains(double v) const;
  std::string describe() const;  // "must be > 0", "must be in [0, 1)"
};
inline constexpr Range kAnyNumber{};
inline constexpr Range kPositive{0.0, true};
inline constexpr Range kNonNegative{0.0, false};
inline constexpr Range kAlbedo{0.0, false, 1.0, true};  // [0, 1): energy must be lost
inline constexpr Range kUnit{0.0, false, 1.0, false};

// A number already read (from JSON or built in code) that is finite and lies in range.
void check_number(double v, const std::string& field, const Range& range = kAnyNumber);
// d normalised (in double: any three floats' length fits); a zero or non-finite d fails.
Vec3 unit_direction(const Vec3& d, const std::string& field);
// A finite number that fits a float and lies in range.
float read_number(const json& v, const std::string& field, const Range& range = kAnyNumber);
Vec3 read_vec3(const json& v, const std::string& field, const Range& range = kAnyNumber);
// A number (grey) or [r, g, b].
Rgb read_rgb(const json& v, const std::string& field, const Range& range);
// A non-zero vector, returned normalised.
Vec3 read_direction(const json& v, const std::string& field);
std::string read_string(const json& v, const std::string& field);
bool read_bool(const json& v, const std::string& field);

// One JSON object being read at a known path.
class JsonObject {
 public:
  JsonObject(const json& value, std::string field);  // errors unless value is an object

  // Rejects keys outside `keys`, suggesting the nearest allowed one (typos); `what` names the
  // kind of object in the message ("a spot light").
  void allow(std::initializer_list<std::string_view> keys, std::string_view what = "") const;
  bool has(std::string_view key) const;
  const json& at(std::string_view key) const;  // error when missing
  const std::string& field() const { return field_; }
  std::string field(std::string_view key) const { return field_key(field_, key); }
  const json& value() const { return value_; }

  float number(std::string_view key, const Range& range = kAnyNumber) const;
  float number_or(std::string_view key, float fallback, const Range& range = kAnyNumber) const;
  Vec3 vec3(std::string_view key, const Range& range = kAnyNumber) const;
  Vec3 vec3_or(std::string_view key, const Vec3& fallback) const;
  Rgb rgb(std::string_view key, const Range& range) const;
  Rgb rgb_or(std::string_view key, const Rgb& fallback, const Range& range) const;
  Vec3 direction(std::string_view key) const;
  Vec3 direction_or(std::string_view key, const Vec3& fallback) const;
  std::string string(std::string_view key) const;
  bool boolean_or(std::string_view key, bool fallback) const;

 private:
  const json& value_;
  std::string field_;
};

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
