#include "config_json.hpp"

#include <cmath>
#include <sstream>

namespace tilf::tracking::detail {

bool Range::contains(double v) const {
  const bool lo_ok = lo_open ? v > lo : v >= lo;
  const bool hi_ok = hi_open ? v < hi : v <= hi;
  return lo_ok && hi_ok;
}

std::string Range::describe() const {
  std::ostringstream s;
  if (std::isinf(hi)) {
    s << "must be " << (lo_open ? "> " : ">= ") << lo;
  } else if (std::isinf(lo)) {
    s << "must be " << (hi_open ? "< " : "<= ") << hi;
  } else {
    s << "must be in " << (lo_open ? "(" : "[") << lo << ", " << hi << (hi_open ? ")" : "]");
  }
  return s.str();
}

void fail(const std::string& field, const std::string& message) {
  throw TrackingConfigError(field, message);
}

double read_number(const json& v, const std::string& field, const Range& range) {
  if (!v.is_number()) fail(field, "must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(field, "must be finite");
  if (!range.contains(d)) {
    std::ostringstream s;
    s << range.describe() << " (got " << d << ")";
    fail(field, s.str());
  }
  return d;
}

Vec3 read_vec3(const json& v, const std::string& field) {
  if (!v.is_array() || v.size() != 3) fail(field, "must be an array of 3 numbers");
  Vec3 out;
  for (int i = 0; i < 3; ++i)
    out[i] = static_cast<float>(read_number(v[i], field + "[" + std::to_string(i) + "]"));
  return out;
}

Reader::Reader(const json& value, std::string field) : value_(value), field_(std::move(field)) {
  if (!value_.is_object()) fail(field_, "must be an object");
}

void Reader::allow(std::initializer_list<std::string_view> keys) const {
  for (const auto& [key, v] : value_.items()) {
    bool known = false;
    for (const auto k : keys)
      known = known || k == key;
    if (!known) {
      std::string list;
      for (const auto k : keys)
        list += (list.empty() ? "" : ", ") + std::string(k);
      fail(field(key), "unknown field (allowed: " + list + ")");
    }
  }
}

bool Reader::has(std::string_view key) const {
  return value_.contains(key);
}

const json& Reader::at(std::string_view key) const {
  const auto it = value_.find(key);
  if (it == value_.end()) fail(field(key), "is required");
  return *it;
}

std::string Reader::field(std::string_view key) const {
  return field_.empty() ? std::string(key) : field_ + "." + std::string(key);
}

double Reader::number(std::string_view key, const Range& range) const {
  return read_number(at(key), field(key), range);
}

double Reader::number_or(std::string_view key, double fallback, const Range& range) const {
  return has(key) ? number(key, range) : fallback;
}

int Reader::integer(std::string_view key, const Range& range) const {
  const json& v = at(key);
  if (!v.is_number_integer()) fail(field(key), "must be an integer");
  const double d = read_number(v, field(key), range);
  if (std::abs(d) > 1e9) fail(field(key), "is out of range");
  return static_cast<int>(d);
}

int Reader::integer_or(std::string_view key, int fallback, const Range& range) const {
  return has(key) ? integer(key, range) : fallback;
}

Vec3 Reader::vec3(std::string_view key) const {
  return read_vec3(at(key), field(key));
}

Vec3 Reader::vec3_or(std::string_view key, const Vec3& fallback) const {
  return has(key) ? vec3(key) : fallback;
}

Vec3 Reader::direction(std::string_view key) const {
  const Vec3 v = vec3(key);
  const float len = glm::length(v);
  if (!(len > 1e-6f)) fail(field(key), "has zero length");
  return v / len;
}

std::string Reader::string(std::string_view key) const {
  const json& v = at(key);
  if (!v.is_string()) fail(field(key), "must be a string");
  return v.get<std::string>();
}

std::string Reader::string_or(std::string_view key, const std::string& fallback) const {
  return has(key) ? string(key) : fallback;
}

bool Reader::boolean_or(std::string_view key, bool fallback) const {
  if (!has(key)) return fallback;
  const json& v = at(key);
  if (!v.is_boolean()) fail(field(key), "must be true or false");
  return v.get<bool>();
}

Reader Reader::object(std::string_view key) const {
  return Reader(at(key), field(key));
}

}  // namespace tilf::tracking::detail
