#pragma once
// The one reader of validated values out of parsed JSON (scenes, light states, objects,
// tracking configs, capture sidecars, request bodies). Every read knows the JSON path of what
// it reads, so each error is a FieldError naming the exact field ("lights[1].radius",
// "markers[0].light_offset[2]"). The text itself goes through parse_json (json_parse.hpp),
// which already refuses duplicate keys and deep nesting.
//
// Numbers come in the precision their caller stores, each rounded at most once from the
// parsed double: read_number/number (float: checked to fit a float), read_double/number_double
// (double), read_integer/integer (exact integers, checked to fit the type).
#include <tilf/render/field_error.hpp>
#include <tilf/render/json_parse.hpp>
#include <tilf/render/math.hpp>

#include <nlohmann/json.hpp>

#include <concepts>
#include <cstdint>
#include <initializer_list>
#include <limits>
#include <string>
#include <string_view>
#include <utility>

namespace tilf::json_reader {

using nlohmann::json;

std::string field_key(const std::string& parent, std::string_view key);  // parent.key
std::string field_index(const std::string& parent, std::size_t i);       // parent[i]

[[noreturn]] void fail(const std::string& field, const std::string& message);  // a FieldError

// Concatenates strings, views and literals. Also sidesteps GCC 12's false -Wrestrict on
// "literal" + std::string&& (GCC bug 105329).
template <typename... Parts>
std::string cat(const Parts&... parts) {
  std::string out;
  (out += ... += parts);
  return out;
}

std::string format_number(double v);
std::string format_vec(const Vec3& v);      // "[x, y, z]"
std::string describe_value(const json& v);  // for "(got X)": a number, "text", or the type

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
inline constexpr Range kUnit{0.0, false, 1.0, false};

// A number already read (from JSON or built in code) that is finite and lies in range.
void check_number(double v, const std::string& field, const Range& range = kAnyNumber);
// d normalised (in double: any three floats' length fits); a zero or non-finite d fails.
Vec3 unit_direction(const Vec3& d, const std::string& field);
// A finite number that fits a float and lies in range.
float read_number(const json& v, const std::string& field, const Range& range = kAnyNumber);
// A finite number that lies in range, at the parsed double's precision.
double read_double(const json& v, const std::string& field, const Range& range = kAnyNumber);
// The integer v holds exactly: an integer as parsed, or an integral float (2.0) up to 2^53
// in magnitude (past it a double may have lost digits, e.g. of nanoseconds, on parsing).
struct JsonInteger {
  bool negative = false;
  std::int64_t below_zero = 0;      // when negative
  std::uint64_t at_least_zero = 0;  // otherwise
};
JsonInteger exact_integer(const json& v, const std::string& field);
[[noreturn]] void fail_integer_range(const std::string& field, const std::string& lo,
                                     const std::string& hi, const json& v);
// An integer that T holds and that lies in range.
template <std::integral T>
T read_integer(const json& v, const std::string& field, const Range& range = kAnyNumber) {
  const JsonInteger n = exact_integer(v, field);
  if (n.negative ? !std::in_range<T>(n.below_zero) : !std::in_range<T>(n.at_least_zero)) {
    fail_integer_range(field, std::to_string(std::numeric_limits<T>::min()),
                       std::to_string(std::numeric_limits<T>::max()), v);
  }
  const T out = n.negative ? static_cast<T>(n.below_zero) : static_cast<T>(n.at_least_zero);
  check_number(static_cast<double>(out), field, range);
  return out;
}
Vec3 read_vec3(const json& v, const std::string& field, const Range& range = kAnyNumber);
// A number (grey) or [r, g, b].
Rgb read_rgb(const json& v, const std::string& field, const Range& range);
// A non-zero vector, returned normalised.
Vec3 read_direction(const json& v, const std::string& field);
std::string read_string(const json& v, const std::string& field);
bool read_bool(const json& v, const std::string& field);
const json& read_array(const json& v, const std::string& field);  // v, when it is an array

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
  double number_double(std::string_view key, const Range& range = kAnyNumber) const;
  double number_double_or(std::string_view key, double fallback,
                          const Range& range = kAnyNumber) const;
  template <std::integral T = int>
  T integer(std::string_view key, const Range& range = kAnyNumber) const {
    return read_integer<T>(at(key), field(key), range);
  }
  template <std::integral T>
  T integer_or(std::string_view key, T fallback, const Range& range = kAnyNumber) const {
    return has(key) ? integer<T>(key, range) : fallback;
  }
  Vec3 vec3(std::string_view key, const Range& range = kAnyNumber) const;
  Vec3 vec3_or(std::string_view key, const Vec3& fallback) const;
  Rgb rgb(std::string_view key, const Range& range) const;
  Rgb rgb_or(std::string_view key, const Rgb& fallback, const Range& range) const;
  Vec3 direction(std::string_view key) const;
  Vec3 direction_or(std::string_view key, const Vec3& fallback) const;
  std::string string(std::string_view key) const;
  std::string string_or(std::string_view key, const std::string& fallback) const;
  bool boolean(std::string_view key) const;
  bool boolean_or(std::string_view key, bool fallback) const;
  const json& array(std::string_view key) const;
  JsonObject object(std::string_view key) const;

 private:
  const json& value_;
  std::string field_;
};

}  // namespace tilf::json_reader
