#include <tilf/capture/probe_manifest.hpp>
#include <tilf/render/json_reader.hpp>

#include <fstream>
#include <stdexcept>
#include <utility>

#include <tilf/capture/sidecar_json.hpp>

namespace tilf::capture {
namespace {

constexpr const char* kManifestFormat = "tilf-probes";
constexpr int kManifestVersion = 1;

nlohmann::json vec(const Vec3& v) {
  return {v.x, v.y, v.z};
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
  const nlohmann::json j = detail::read_sidecar_json(path, "manifest");
  return detail::naming_file(path, [&] {
    using json_reader::fail;
    using json_reader::JsonObject;
    const JsonObject root(j, "");
    detail::check_sidecar_format(root, kManifestFormat, kManifestVersion);
    ProbeManifest m;
    m.scene = root.string_or("scene", "");
    m.scene_hash = root.string_or("scene_hash", "");
    const JsonObject region = root.object("capture_region");
    m.capture_region.lo = region.vec3("min");
    m.capture_region.hi = region.vec3("max");
    m.light_state = root.has("light_state") ? root.at("light_state") : nlohmann::json::object();
    const nlohmann::json& probes = root.array("probes");
    for (std::size_t i = 0; i < probes.size(); ++i) {
      const JsonObject pj(probes[i], json_reader::field_index("probes", i));
      ProbeRecord p;
      p.id = pj.integer_or("id", static_cast<int>(i));
      p.image = pj.string_or("image", "");
      if (p.image.empty()) fail(pj.field("image"), "missing");
      p.mask = pj.string_or("mask", "");
      p.position = pj.vec3("position");
      if (pj.has("orientation")) {
        const nlohmann::json& o = pj.array("orientation");
        if (o.size() != 3) fail(pj.field("orientation"), "expected three axis vectors");
        for (std::size_t k = 0; k < 3; ++k) {
          p.orientation[static_cast<int>(k)] =
              json_reader::read_vec3(o[k], json_reader::field_index(pj.field("orientation"), k));
        }
      }
      p.width = pj.integer_or("width", 0);
      p.height = pj.integer_or("height", 0);
      p.spp = pj.integer_or("spp", 0);
      p.seed = pj.integer_or("seed", std::uint64_t{0});
      m.probes.push_back(p);
    }
    return m;
  });
}

}  // namespace tilf::capture
