#include <tilf/capture/probe_manifest.hpp>

#include <fstream>
#include <stdexcept>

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

}  // namespace

void write_probe_manifest(const std::filesystem::path& path, const ProbeManifest& m) {
  nlohmann::json probes = nlohmann::json::array();
  for (const ProbeRecord& p : m.probes) {
    probes.push_back(
        {{"id", p.id},
         {"image", p.image},
         {"position", vec(p.position)},
         {"orientation", {vec(p.orientation[0]), vec(p.orientation[1]), vec(p.orientation[2])}},
         {"width", p.width},
         {"height", p.height},
         {"spp", p.spp},
         {"seed", p.seed}});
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
    j = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    throw std::runtime_error(path.string() + ": not valid JSON: " + e.what());
  }
  if (j.value("format", "") != kManifestFormat)
    fail(path, "format", std::string("expected \"") + kManifestFormat + "\"");
  if (j.value("version", 0) != kManifestVersion) fail(path, "version", "unsupported (expected 1)");
  ProbeManifest m;
  m.scene = j.value("scene", "");
  m.scene_hash = j.value("scene_hash", "");
  if (!j.contains("capture_region")) fail(path, "capture_region", "missing");
  m.capture_region.lo =
      read_vec(path, j["capture_region"].value("min", nlohmann::json()), "capture_region.min");
  m.capture_region.hi =
      read_vec(path, j["capture_region"].value("max", nlohmann::json()), "capture_region.max");
  m.light_state = j.value("light_state", nlohmann::json::object());
  if (!j.contains("probes") || !j["probes"].is_array()) fail(path, "probes", "expected an array");
  for (std::size_t i = 0; i < j["probes"].size(); ++i) {
    const auto& pj = j["probes"][i];
    const std::string f = "probes[" + std::to_string(i) + "]";
    ProbeRecord p;
    p.id = pj.value("id", static_cast<int>(i));
    p.image = pj.value("image", "");
    if (p.image.empty()) fail(path, f + ".image", "missing");
    p.position = read_vec(path, pj.value("position", nlohmann::json()), f + ".position");
    if (pj.contains("orientation")) {
      const auto& o = pj["orientation"];
      if (!o.is_array() || o.size() != 3)
        fail(path, f + ".orientation", "expected three axis vectors");
      for (int k = 0; k < 3; ++k)
        p.orientation[k] = read_vec(path, o[k], f + ".orientation[" + std::to_string(k) + "]");
    }
    p.width = pj.value("width", 0);
    p.height = pj.value("height", 0);
    p.spp = pj.value("spp", 0);
    p.seed = pj.value("seed", std::uint64_t{0});
    m.probes.push_back(p);
  }
  return m;
}

}  // namespace tilf::capture
