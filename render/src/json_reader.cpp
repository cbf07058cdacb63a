// Validated reads from JSON, each error naming its JSON path (see json_reader.hpp), and
// parse_json (json_parse.hpp), whose errors use the same paths.
#include <tilf/render/json_reader.hpp>

#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>
#include <utility>
#include <vector>

namespace tilf::json_reader {

std::string field_key(const std::string& parent, std::string_view key) {
  return parent.empty() ? std::string(key) : parent + "." + std::string(key);
}

std::string field_index(const std::string& parent, std::size_t i) {
  return parent + "[" + std::to_string(i) + "]";
}

void fail(const std::string& field, const std::string& message) {
  throw FieldError(field, message);
}

std::string format_number(double v) {
  std::ostringstream out;
  out << v;
  return out.str();
}

std::string format_vec(const Vec3& v) {
  return cat("[", format_number(v.x), ", ", format_number(v.y), ", ", format_number(v.z), "]");
}

bool Range::contains(double v) const {
  const bool above = lo_open ? v > lo : v >= lo;
  const bool below = hi_open ? v < hi : v <= hi;
  return above && below;
}

std::string Range::describe() const {
  const bool has_lo = std::isfinite(lo);
  const bool has_hi = std::isfinite(hi);
  if (has_lo && has_hi) {
    return std::string("must be in ") + (lo_open ? "(" : "[") + format_number(lo) + ", " +
           format_number(hi) + (hi_open ? ")" : "]");
  }
  if (has_lo) return std::string("must be ") + (lo_open ? "> " : ">= ") + format_number(lo);
  if (has_hi) return std::string("must be ") + (hi_open ? "< " : "<= ") + format_number(hi);
  return "must be a number";
}

std::string describe_value(const json& v) {
  if (v.is_number_unsigned()) return std::to_string(v.get<std::uint64_t>());
  if (v.is_number_integer()) return std::to_string(v.get<std::int64_t>());
  if (v.is_number()) return format_number(v.get<double>());
  if (v.is_string()) return "\"" + v.get<std::string>() + "\"";
  return v.type_name();
}

namespace {

std::size_t edit_distance(std::string_view a, std::string_view b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j)
    row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t substitution = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      diagonal = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, substitution});
    }
  }
  return row[b.size()];
}

}  // namespace

namespace {

// v as parsed (a double), when it is a finite number.
double finite_number(const json& v, const std::string& field) {
  if (!v.is_number()) fail(field, "must be a number (got " + describe_value(v) + ")");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(field, "must be finite (got " + format_number(d) + ")");
  return d;
}

}  // namespace

float read_number(const json& v, const std::string& field, const Range& range) {
  const double d = finite_number(v, field);
  if (std::fabs(d) > static_cast<double>(std::numeric_limits<float>::max())) {
    fail(field, "is out of single-precision range (got " + format_number(d) + ")");
  }
  check_number(d, field, range);
  return static_cast<float>(d);
}

double read_double(const json& v, const std::string& field, const Range& range) {
  const double d = finite_number(v, field);
  check_number(d, field, range);
  return d;
}

JsonInteger exact_integer(const json& v, const std::string& field) {
  if (v.is_number_unsigned()) return {false, 0, v.get<std::uint64_t>()};
  if (v.is_number_integer()) {
    const std::int64_t i = v.get<std::int64_t>();
    return i < 0 ? JsonInteger{true, i, 0} : JsonInteger{false, 0, static_cast<std::uint64_t>(i)};
  }
  if (v.is_number_float()) {
    // Every integer up to 2^53 is a double; past it a double may have lost digits on parsing.
    constexpr double kExact = 9007199254740992.0;  // 2^53
    const double d = v.get<double>();
    if (d == std::floor(d) && std::fabs(d) <= kExact) {
      return d < 0.0 ? JsonInteger{true, static_cast<std::int64_t>(d), 0}
                     : JsonInteger{false, 0, static_cast<std::uint64_t>(d)};
    }
  }
  fail(field, "must be an integer (got " + describe_value(v) + ")");
}

void fail_integer_range(const std::string& field, const std::string& lo, const std::string& hi,
                        const json& v) {
  fail(field, cat("must be an integer in [", lo, ", ", hi, "] (got ", describe_value(v), ")"));
}

void check_number(double v, const std::string& field, const Range& range) {
  if (!std::isfinite(v)) fail(field, "must be finite (got " + format_number(v) + ")");
  if (!range.contains(v)) fail(field, range.describe() + " (got " + format_number(v) + ")");
}

Vec3 read_vec3(const json& v, const std::string& field, const Range& range) {
  if (!v.is_array() || v.size() != 3) {
    fail(field, "must be an array of 3 numbers (got " +
                    (v.is_array() ? std::to_string(v.size()) + " elements" : describe_value(v)) +
                    ")");
  }
  Vec3 out;
  for (int i = 0; i < 3; ++i) {
    out[i] = read_number(v[static_cast<std::size_t>(i)], field_index(field, i), range);
  }
  return out;
}

Rgb read_rgb(const json& v, const std::string& field, const Range& range) {
  if (v.is_number()) return Rgb(read_number(v, field, range));
  if (!v.is_array()) {
    fail(field, "must be a number or an array [r, g, b] (got " + describe_value(v) + ")");
  }
  return read_vec3(v, field, range);
}

Vec3 read_direction(const json& v, const std::string& field) {
  return unit_direction(read_vec3(v, field), field);
}

Vec3 unit_direction(const Vec3& d, const std::string& field) {
  if (!is_finite(d)) fail(field, "must be finite (got " + format_vec(d) + ")");
  // In double: in float, a length past 1.8e19 overflows (the vector would normalise to zero)
  // and one of tiny components underflows to zero; a double holds any three floats' length.
  const glm::dvec3 e(d);
  const double len = glm::length(e);
  if (!(len > 0.0)) fail(field, "direction has zero length");
  return Vec3(e / len);
}

std::string read_string(const json& v, const std::string& field) {
  if (!v.is_string()) fail(field, "must be a string (got " + describe_value(v) + ")");
  return v.get<std::string>();
}

bool read_bool(const json& v, const std::string& field) {
  if (!v.is_boolean()) fail(field, "must be true or false (got " + describe_value(v) + ")");
  return v.get<bool>();
}

const json& read_array(const json& v, const std::string& field) {
  if (!v.is_array()) fail(field, "must be an array (got " + describe_value(v) + ")");
  return v;
}

JsonObject::JsonObject(const json& value, std::string field)
    : value_(value), field_(std::move(field)) {
  if (!value_.is_object()) fail(field_, "must be an object (got " + describe_value(value_) + ")");
}

void JsonObject::allow(std::initializer_list<std::string_view> keys, std::string_view what) const {
  for (const auto& [key, unused] : value_.items()) {
    if (std::find(keys.begin(), keys.end(), key) != keys.end()) continue;
    std::string message = "unknown key";
    if (!what.empty()) message += cat(" for ", what);
    // A near miss is almost always a typo: name it rather than list everything.
    // Tolerance grows with the key's length; short keys need a closer match.
    std::string_view nearest;
    std::size_t best = std::numeric_limits<std::size_t>::max();
    for (const auto k : keys) {
      const std::size_t d = edit_distance(key, k);
      if (d < best && d <= k.size() / 3 + 1 && d < k.size()) best = d, nearest = k;
    }
    if (!nearest.empty()) {
      message += cat(" (did you mean '", nearest, "'?)");
    } else {
      message += " (allowed:";
      for (const auto k : keys)
        message += cat(" ", k);
      message += ")";
    }
    fail(field(key), message);
  }
}

bool JsonObject::has(std::string_view key) const {
  return value_.contains(key);
}

const json& JsonObject::at(std::string_view key) const {
  const auto it = value_.find(key);
  if (it == value_.end()) fail(field(key), "missing (it is required)");
  return *it;
}

float JsonObject::number(std::string_view key, const Range& range) const {
  return read_number(at(key), field(key), range);
}

float JsonObject::number_or(std::string_view key, float fallback, const Range& range) const {
  return has(key) ? number(key, range) : fallback;
}

double JsonObject::number_double(std::string_view key, const Range& range) const {
  return read_double(at(key), field(key), range);
}

double JsonObject::number_double_or(std::string_view key, double fallback,
                                    const Range& range) const {
  return has(key) ? number_double(key, range) : fallback;
}

Vec3 JsonObject::vec3(std::string_view key, const Range& range) const {
  return read_vec3(at(key), field(key), range);
}

Vec3 JsonObject::vec3_or(std::string_view key, const Vec3& fallback) const {
  return has(key) ? vec3(key) : fallback;
}

Rgb JsonObject::rgb(std::string_view key, const Range& range) const {
  return read_rgb(at(key), field(key), range);
}

Rgb JsonObject::rgb_or(std::string_view key, const Rgb& fallback, const Range& range) const {
  return has(key) ? rgb(key, range) : fallback;
}

Vec3 JsonObject::direction(std::string_view key) const {
  return read_direction(at(key), field(key));
}

Vec3 JsonObject::direction_or(std::string_view key, const Vec3& fallback) const {
  return has(key) ? direction(key) : fallback;
}

std::string JsonObject::string(std::string_view key) const {
  return read_string(at(key), field(key));
}

std::string JsonObject::string_or(std::string_view key, const std::string& fallback) const {
  return has(key) ? string(key) : fallback;
}

bool JsonObject::boolean(std::string_view key) const {
  return read_bool(at(key), field(key));
}

bool JsonObject::boolean_or(std::string_view key, bool fallback) const {
  return has(key) ? boolean(key) : fallback;
}

const json& JsonObject::array(std::string_view key) const {
  return read_array(at(key), field(key));
}

JsonObject JsonObject::object(std::string_view key) const {
  return JsonObject(at(key), field(key));
}

}  // namespace tilf::json_reader

namespace tilf {

nlohmann::json parse_json(std::string_view text, const JsonLimits& limits) {
  using nlohmann::json;
  // The parser callback sees every container and key; a stack of the open containers knows
  // where the parser is. Paths are built only for an error: most text is fine.
  struct Open {
    bool is_array = false;
    std::set<std::string> keys;        // object: the keys seen so far
    const std::string* key = nullptr;  // object: the key whose value comes next (in keys)
    std::size_t index = 0;             // array: the index of the next element
  };
  std::vector<Open> open;
  const auto here = [&] {  // the path of the value the parser is at
    std::string path;
    for (const Open& o : open) {
      if (o.is_array) {
        path = json_reader::field_index(path, o.index);
      } else if (o.key != nullptr) {
        path = json_reader::field_key(path, *o.key);
      }
    }
    return path;
  };
  const auto element_done = [&] {
    if (!open.empty() && open.back().is_array) ++open.back().index;
  };
  const json::parser_callback_t track = [&](int, json::parse_event_t event, json& parsed) {
    switch (event) {
      case json::parse_event_t::object_start:
      case json::parse_event_t::array_start:
        // Refused as it opens, so nothing deeper is ever built.
        if (std::cmp_greater_equal(open.size(), limits.max_depth)) {
          throw JsonError(here(), "nesting deeper than " + std::to_string(limits.max_depth), false,
                          0);
        }
        open.push_back({event == json::parse_event_t::array_start, {}, nullptr, 0});
        break;
      case json::parse_event_t::key: {
        Open& object = open.back();
        const auto [it, added] = object.keys.insert(parsed.get<std::string>());
        object.key = &*it;
        if (!added) throw JsonError(here(), "duplicate key", false, 0);
        break;
      }
      case json::parse_event_t::object_end:
      case json::parse_event_t::array_end:
        open.pop_back();
        element_done();
        break;
      case json::parse_event_t::value:
        element_done();
        break;
    }
    return true;
  };
  // nlohmann's message without its "[json.exception.parse_error.101] " tag: line, column, why.
  const auto reason = [](const json::exception& e) {
    std::string why = e.what();
    if (const auto end_of_tag = why.find("] ");
        why.starts_with("[json.") && end_of_tag != std::string::npos) {
      why.erase(0, end_of_tag + 2);
    }
    return "invalid JSON: " + why;
  };
  try {
    return json::parse(text.begin(), text.end(), track);
  } catch (const json::parse_error& e) {
    throw JsonError("", reason(e), true, e.byte);
  } catch (const json::exception& e) {  // a number beyond double (1e999): JSON we cannot hold
    throw JsonError("", reason(e), false, 0);
  }
}

}  // namespace tilf
