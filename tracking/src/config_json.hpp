#pragma once
// Private to tracking/src: reading validated values out of the tracking config JSON. Every
// reader knows its JSON path, so each error is a TrackingConfigError naming the exact field
// ("markers[1].light_offset[2]"), in the style of render's scene loader.
#include <tilf/render/math.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <nlohmann/json.hpp>

#include <initializer_list>
#include <limits>
#include <string>
#include <string_view>

namespace tilf::tracking::detail {

using nlohmann::json;

// Allowed interval of a number; open ends exclude the bound.
struct Range {
  double lo = -std::numeric_limits<double>::infinity();
  bool lo_open = false;
  double hi = std::numeric_limits<double>::infinity();
  bool hi_open = false;
  bool contains(double v) const;
  std::string describe() const;
};
inline constexpr Range kAny{};
inline constexpr Range kPositive{0.0, true};
inline constexpr Range kNonNegative{0.0, false};

[[noreturn]] void fail(const std::string& field, const std::string& message);

class Reader {
 public:
  Reader(const json& value, std::string field);  // errors unless value is an object

  void allow(std::initializer_list<std::string_view> keys) const;
  bool has(std::string_view key) const;
  const json& at(std::string_view key) const;
  std::string field(std::string_view key) const;
  const std::string& field() const { return field_; }

  double number(std::string_view key, const Range& range = kAny) const;
  double number_or(std::string_view key, double fallback, const Range& range = kAny) const;
  int integer(std::string_view key, const Range& range = kAny) const;
  int integer_or(std::string_view key, int fallback, const Range& range = kAny) const;
  Vec3 vec3(std::string_view key) const;
  Vec3 vec3_or(std::string_view key, const Vec3& fallback) const;
  Vec3 direction(std::string_view key) const;  // non-zero, normalised
  std::string string(std::string_view key) const;
  std::string string_or(std::string_view key, const std::string& fallback) const;
  bool boolean_or(std::string_view key, bool fallback) const;
  Reader object(std::string_view key) const;

 private:
  const json& value_;
  std::string field_;
};

double read_number(const json& v, const std::string& field, const Range& range = kAny);
Vec3 read_vec3(const json& v, const std::string& field);

}  // namespace tilf::tracking::detail
