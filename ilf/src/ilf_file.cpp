#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/tilf_file.hpp>
#include <tilf/render/json_parse.hpp>

#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace tilf::ilf {
namespace {

nlohmann::json vec(const Vec3& v) {
  return {v.x, v.y, v.z};
}
Vec3 vec(const nlohmann::json& j) {
  return {j.at(0).get<float>(), j.at(1).get<float>(), j.at(2).get<float>()};
}

std::string text_of(std::span<const std::byte> bytes) {
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
}

// An integer header field that int holds: nlohmann's get<int>() of 1e10 is undefined
// behaviour (found by tests/fuzz, tilf). Throws std::invalid_argument naming the field.
int header_int(const nlohmann::json& header, const char* key) {
  const auto it = header.find(key);
  if (it != header.end() && it->is_number_integer() && std::in_range<int>(it->get<std::int64_t>()))
    return static_cast<int>(it->get<std::int64_t>());
  throw std::invalid_argument(std::string("header field '") + key + "' must be an integer");
}

}  // namespace

nlohmann::json light_to_json(const Light& l) {
  return {{"id", l.id},
          {"type", light_type_name(l.type)},
          {"position", vec(l.position)},
          {"direction", vec(l.direction)},
          {"tangent", vec(l.tangent)},
          {"emission", vec(l.emission)},
          {"radius", l.radius},
          {"cone_angle", l.cone_angle},
          {"falloff", l.falloff},
          {"width", l.width},
          {"height", l.height},
          {"two_sided", l.two_sided},
          {"intensity", l.intensity},
          {"color", vec(l.color)},
          {"on", l.on}};
}

Light light_from_json(const nlohmann::json& j) {
  Light l;
  l.id = j.at("id").get<std::string>();
  const auto type = light_type_from_name(j.at("type").get<std::string>());
  if (!type)
    throw std::runtime_error("unknown light type '" + j.at("type").get<std::string>() + "'");
  l.type = *type;
  l.position = vec(j.at("position"));
  l.direction = vec(j.at("direction"));
  l.tangent = vec(j.at("tangent"));
  l.emission = vec(j.at("emission"));
  l.radius = j.at("radius").get<float>();
  l.cone_angle = j.at("cone_angle").get<float>();
  l.falloff = j.at("falloff").get<float>();
  l.width = j.at("width").get<float>();
  l.height = j.at("height").get<float>();
  l.two_sided = j.at("two_sided").get<bool>();
  l.intensity = j.at("intensity").get<float>();
  l.color = vec(j.at("color"));
  l.on = j.at("on").get<bool>();
  return l;
}

void save_ilf(const std::filesystem::path& path, const Ilf& ilf) {
  const Layout& l = ilf.layout;
  if (ilf.table.size() != l.entry_count || ilf.hits.size() != l.entry_count) {
    throw std::invalid_argument("save_ilf " + path.string() +
                                ": table and hit map must have one element per entry");
  }
  nlohmann::json lights = nlohmann::json::array();
  for (const Light& light : ilf.lights)
    lights.push_back(light_to_json(light));
  nlohmann::json cells = nlohmann::json::array();
  for (const auto& c : l.cells)
    cells.push_back({c.x, c.y});
  TilfWriter w;
  w.set_header(
      {{"format", kIlfFormat},
       {"layout_version", kIlfLayoutVersion},
       {"region", {{"min", vec(l.region.lo)}, {"max", vec(l.region.hi)}}},
       {"face_res", l.face_res},
       {"dir_res", l.dir_res},
       {"cells", cells},
       {"entries", l.entry_count},
       {"faces", {"-x", "+x", "-y", "+y", "-z", "+z"}},
       {"entry_order", "face, cell row j, cell column i, direction row b, direction column a"},
       {"direction_map",
        "equal-area concentric square -> hemisphere about the outward face normal"},
       {"units", {{"length", "m"}, {"radiance", "W sr^-1 m^-2"}}},
       {"radiance_type", "f32 rgb"},
       {"scene_hash", ilf.scene_hash}});
  static_assert(sizeof(Rgb) == 3 * sizeof(float));
  w.add_section("radiance",
                std::span(reinterpret_cast<const float*>(ilf.table.data()), 3 * ilf.table.size()));
  w.add_section("hitmap", std::as_bytes(std::span(ilf.hits)));
  const std::string lights_text = lights.dump();
  const std::string prov_text = ilf.provenance.dump();
  w.add_section("lights", std::as_bytes(std::span(lights_text.data(), lights_text.size())));
  w.add_section("provenance", std::as_bytes(std::span(prov_text.data(), prov_text.size())));
  w.write(path);
}

Ilf load_ilf(const std::filesystem::path& path) {
  const TilfFile file = TilfFile::open(path);
  const auto fail = [&](const std::string& what) -> std::runtime_error {
    return std::runtime_error(path.string() + ": " + what);
  };
  const nlohmann::json& h = file.header();
  // Compared as JSON values: no conversion that could throw or overflow.
  if (!h.contains("format") || h["format"] != kIlfFormat)
    throw fail("not an ILF database (header format is not \"tilf-ilf\")");
  const nlohmann::json version = h.value("layout_version", nlohmann::json(0));
  if (version != kIlfLayoutVersion) {
    throw fail("ILF layout version " + version.dump() + ", this build reads version " +
               std::to_string(kIlfLayoutVersion));
  }
  Ilf ilf;
  try {
    Bounds3 region;
    region.lo = vec(h.at("region").at("min"));
    region.hi = vec(h.at("region").at("max"));
    ilf.layout = Layout::make(region, header_int(h, "face_res"), header_int(h, "dir_res"));
    ilf.scene_hash = h.value("scene_hash", "");
    for (const auto& lj : parse_json(text_of(file.section("lights"))))
      ilf.lights.push_back(light_from_json(lj));
    ilf.provenance = parse_json(text_of(file.section("provenance")));
  } catch (const nlohmann::json::exception& e) {
    throw fail(std::string("malformed header or light section: ") + e.what());
  } catch (const JsonError& e) {
    throw fail(std::string("malformed light or provenance section: ") + e.what());
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  }
  if (h.value("entries", nlohmann::json(0)) != ilf.layout.entry_count)
    throw fail("header entry count disagrees with its layout");
  const auto table = file.typed<float>("radiance", ElementType::kF32);
  const auto hits = file.section("hitmap");
  if (table.size() != 3 * ilf.layout.entry_count)
    throw fail("section 'radiance' has the wrong size for the layout");
  if (hits.size() != sizeof(HitRecord) * ilf.layout.entry_count)
    throw fail("section 'hitmap' has the wrong size for the layout");
  // Copied out of the mapping: the table is small next to the renders it serves, and an owned
  // Ilf can be updated by DCP without touching the file.
  ilf.table.resize(ilf.layout.entry_count);
  std::memcpy(ilf.table.data(), table.data(), table.size_bytes());
  ilf.hits.resize(ilf.layout.entry_count);
  std::memcpy(ilf.hits.data(), hits.data(), hits.size());
  for (const HitRecord& r : ilf.hits) {
    if (r.kind > HitKind::Light || (r.flags & ~kHitKnownFlags) != 0 ||
        (r.kind == HitKind::Light &&
         (r.light < 0 || r.light >= static_cast<int>(ilf.lights.size())))) {
      throw fail("section 'hitmap' holds an invalid record");
    }
  }
  return ilf;
}

}  // namespace tilf::ilf
