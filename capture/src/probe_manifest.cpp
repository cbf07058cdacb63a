#include <tilf/capture/probe_manifest.hpp>
#include <tilf/render/json_parse.hpp>

#include <cmath>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <utility>

namespace tilf::capture {
namespace {

constexpr const char* kManifestFormat = "tilf-probes";
constexpr int kManifestVersion = 1;

nlohmann::json vec(const Vec3& v) {
  return {v.x, v.y, v.z};
}

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& field,
                       const std::string& what) {
  throw std::runtime_error(path.string() + ": " + field + ": " + what);
}

Vec3 read_vec(const std::filesystem::path& path, const nlohmann::json& j,
              const std::string& field) {
  if (!j.is_array() || j.size() != 3) fail(path, field, "expected [x, y, z]");
  Vec3 v;
  for (int k = 0; k < 3; ++k) {
    if (!j[k].is_number()) fail(path, field + "[" + std::to_string(k) + "]", "expected a number");
    v[k] = j[k].get<float>();
  }
  if (!is_finite(v)) fail(path, field, "not finite");
  return v;
}

// The manifest's fields are read through these, never with nlohmann's value()/get<>(): those
// throw json::type_error (no field named) for a wrong type, truncate 2.5 to 2, and convert
// 1e10 to int with undefined behaviour (found by tests/fuzz, probe_manifest).
const nlohmann::json& object_at(const std::filesystem::path& path, const nlohmann::json& j,
                                const std::string& field) {
  if (!j.is_object()) fail(path, field, "expected an object");
  return j;
}

const nlohmann::json* member(const nlohmann::json& object, const char* key) {
  const auto it = object.find(key);
  return it == object.end() ? nullptr : &*it;
}

std::string read_text(const std::filesystem::path& path, const nlohmann::json& object,
                      const char* key, const std::string& field) {
  const nlohmann::json* v = member(object, key);
  if (!v) return "";
  if (!v->is_string()) fail(path, field, "expected a string");
  return v->get<std::string>();
}

// An integral number (2 or 2.0) that T holds, or fallback when the key is absent.
template <typename T>
T read_integer(const std::filesystem::path& path, const nlohmann::json& object, const char* key,
               const std::string& field, T fallback) {
  const nlohmann::json* v = member(object, key);
  if (!v) return fallback;
  if (v->is_number_unsigned() && std::in_range<T>(v->get<std::uint64_t>()))
    return static_cast<T>(v->get<std::uint64_t>());
  if (v->is_number_integer() && std::in_range<T>(v->get<std::int64_t>()))
    return static_cast<T>(v->get<std::int64_t>());
  if (v->is_number_float()) {
    // Both bounds are powers of two, exact in a double.
    const double d = v->get<double>();
    const double lo = static_cast<double>(std::numeric_limits<T>::min());
    const double past_hi = static_cast<double>(std::numeric_limits<T>::max() / 2 + 1) * 2.0;
    if (d >= lo && d < past_hi && d == std::floor(d)) return static_cast<T>(d);
  }
  fail(path, field,
       "expected an integer in [" + std::to_string(std::numeric_limits<T>::min()) + ", " +
           std::to_string(std::numeric_limits<T>::max()) + "]");
}

}  // namespace

void write_probe_manifest(const std::filesystem::path& path, const ProbeManifest& m) {
  nlohmann::json probes = nlohmann::json::array();
  for (const ProbeRecord& p : m.probes) {
    nlohmann::json pj = {
        {"id", p.id},
        {"image", p.image},
        {"position", vec(p.position)},
        {"orientation", {vec(p.orientation[0]), vec(p.orientation[1]), vec(p.orientation[2])}},
        {"width", p.width},
        {"height", p.height},
        {"spp", p.spp},
        {"seed", p.seed}};
    if (!p.mask.empty()) pj["mask"] = p.mask;
    probes.push_back(std::move(pj));
  }
  const nlohmann::json j = {
      {"format", kManifestFormat},
      {"version", kManifestVersion},
      {"scene", m.scene},
      {"scene_hash", m.scene_hash},
      {"capture_region", {{"min", vec(m.capture_region.lo)}, {"max", vec(m.capture_region.hi)}}},
      // Stated for human readers; the formula is tilf/render/latlong.hpp.
      {"mapping",
       "latlong: u -> azimuth 2*pi*u from -Z towards +X about +Y; v -> polar pi*v from +Y"},
      {"light_state", m.light_state},
      {"probes", probes}};
  std::ofstream out(path);
  out << j.dump(2) << "\n";
  if (!out) throw std::runtime_error(path.string() + ": cannot write the manifest");
}

ProbeManifest read_probe_manifest(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error(path.string() + ": cannot open the manifest");
  nlohmann::json j;
  try {
    j = parse_json(std::string(std::istreambuf_iterator<char>(in), {}));
  } catch (const JsonError& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
  object_at(path, j, "(the document)");
  if (read_text(path, j, "format", "format") != kManifestFormat)
    fail(path, "format", std::string("expected \"") + kManifestFormat + "\"");
  if (read_integer(path, j, "version", "version", 0) != kManifestVersion)
    fail(path, "version", "unsupported (expected 1)");
  ProbeManifest m;
  m.scene = read_text(path, j, "scene", "scene");
  m.scene_hash = read_text(path, j, "scene_hash", "scene_hash");
  const nlohmann::json* region = member(j, "capture_region");
  if (!region) fail(path, "capture_region", "missing");
  object_at(path, *region, "capture_region");
  const nlohmann::json none;
  const nlohmann::json* lo = member(*region, "min");
  const nlohmann::json* hi = member(*region, "max");
  m.capture_region.lo = read_vec(path, lo ? *lo : none, "capture_region.min");
  m.capture_region.hi = read_vec(path, hi ? *hi : none, "capture_region.max");
  const nlohmann::json* state = member(j, "light_state");
  m.light_state = state ? *state : nlohmann::json::object();
  const nlohmann::json* probes = member(j, "probes");
  if (!probes || !probes->is_array()) fail(path, "probes", "expected an array");
  for (std::size_t i = 0; i < probes->size(); ++i) {
    const std::string f = "probes[" + std::to_string(i) + "]";
    const nlohmann::json& pj = object_at(path, (*probes)[i], f);
    ProbeRecord p;
    p.id = read_integer(path, pj, "id", f + ".id", static_cast<int>(i));
    p.image = read_text(path, pj, "image", f + ".image");
    if (p.image.empty()) fail(path, f + ".image", "missing");
    p.mask = read_text(path, pj, "mask", f + ".mask");
    const nlohmann::json* position = member(pj, "position");
    p.position = read_vec(path, position ? *position : none, f + ".position");
    if (const nlohmann::json* o = member(pj, "orientation")) {
      if (!o->is_array() || o->size() != 3)
        fail(path, f + ".orientation", "expected three axis vectors");
      for (int k = 0; k < 3; ++k)
        p.orientation[k] = read_vec(path, (*o)[k], f + ".orientation[" + std::to_string(k) + "]");
    }
    p.width = read_integer(path, pj, "width", f + ".width", 0);
    p.height = read_integer(path, pj, "height", f + ".height", 0);
    p.spp = read_integer(path, pj, "spp", f + ".spp", 0);
    p.seed = read_integer(path, pj, "seed", f + ".seed", std::uint64_t{0});
    m.probes.push_back(p);
  }
  return m;
}

}  // namespace tilf::capture
