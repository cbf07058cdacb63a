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

// The atlas sections, copied out of the mapping and checked (SurfaceAtlas::prepare).
template <class Fail>
SurfaceAtlas load_atlas(const TilfFile& file, const Fail& fail) {
  SurfaceAtlas a;
  const auto charts = file.section("atlas_charts");
  if (charts.size() % sizeof(AtlasChart) != 0)
    throw fail("section 'atlas_charts' is not a whole number of charts");
  a.charts.resize(charts.size() / sizeof(AtlasChart));
  std::memcpy(a.charts.data(), charts.data(), charts.size());
  const auto rgb = [&](const char* name) {
    const auto f = file.typed<float>(name, ElementType::kF32);
    if (f.size() % 3 != 0) throw fail(std::string("section '") + name + "' is not RGB triples");
    std::vector<Rgb> out(f.size() / 3);
    std::memcpy(out.data(), f.data(), f.size_bytes());
    return out;
  };
  a.radiance = rgb("atlas_radiance");
  const auto dev = file.typed<float>("atlas_deviation", ElementType::kF32);
  a.deviation.assign(dev.begin(), dev.end());
  const auto views = file.typed<std::uint8_t>("atlas_views", ElementType::kU8);
  a.views.assign(views.begin(), views.end());
  const auto flags = file.typed<std::uint8_t>("atlas_flags", ElementType::kU8);
  a.flags.assign(flags.begin(), flags.end());
  const nlohmann::json& d = file.header().value("distant", nlohmann::json::array());
  if (!d.is_array() || d.size() != 2 || !d[0].is_number_integer() || !d[1].is_number_integer() ||
      !std::in_range<int>(d[0].get<std::int64_t>()) ||
      !std::in_range<int>(d[1].get<std::int64_t>()))
    throw fail("header field 'distant' must be [width, height]");
  a.distant.width = static_cast<int>(d[0].get<std::int64_t>());
  a.distant.height = static_cast<int>(d[1].get<std::int64_t>());
  a.distant.pixels = rgb("atlas_distant");
  if (a.distant.width < 0 || a.distant.height < 0 ||
      a.distant.pixels.size() != static_cast<std::size_t>(a.distant.width) * a.distant.height)
    throw fail("section 'atlas_distant' disagrees with header field 'distant'");
  // Glossy surfaces are optional (an atlas of a Lambertian room has none).
  if (file.has_section("atlas_glossy") != file.has_section("atlas_gloss"))
    throw fail("sections 'atlas_glossy' and 'atlas_gloss' must come together");
  if (file.has_section("atlas_glossy")) {
    const auto glossy = file.section("atlas_glossy");
    if (glossy.size() % sizeof(AtlasGloss) != 0)
      throw fail("section 'atlas_glossy' is not a whole number of glossy surfaces");
    a.glossy.resize(glossy.size() / sizeof(AtlasGloss));
    std::memcpy(a.glossy.data(), glossy.data(), glossy.size());
    const auto gloss = file.typed<float>("atlas_gloss", ElementType::kF32);
    a.gloss.assign(gloss.begin(), gloss.end());
  }
  for (const Rgb& v : a.radiance)
    if (!is_finite(v)) throw fail("section 'atlas_radiance' holds a non-finite value");
  try {
    a.prepare();
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  }
  return a;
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
  const bool atlas = ilf.atlas != nullptr;
  if (!atlas && (ilf.table.size() != l.entry_count || ilf.hits.size() != l.entry_count)) {
    throw std::invalid_argument("save_ilf " + path.string() +
                                ": table and hit map must have one element per entry");
  }
  nlohmann::json lights = nlohmann::json::array();
  for (const Light& light : ilf.lights)
    lights.push_back(light_to_json(light));
  nlohmann::json cells = nlohmann::json::array();
  for (const auto& c : l.cells)
    cells.push_back({c.x, c.y});
  nlohmann::json header = {{"format", kIlfFormat},
                           {"layout_version", kIlfLayoutVersion},
                           {"representation", atlas ? "atlas" : "table"},
                           {"region", {{"min", vec(l.region.lo)}, {"max", vec(l.region.hi)}}},
                           {"face_res", l.face_res},
                           {"dir_res", l.dir_res},
                           {"units", {{"length", "m"}, {"radiance", "W sr^-1 m^-2"}}},
                           {"radiance_type", "f32 rgb"},
                           {"scene_hash", ilf.scene_hash}};
  TilfWriter w;
  static_assert(sizeof(Rgb) == 3 * sizeof(float));
  const auto floats = [](std::span<const Rgb> v) {
    return std::span(reinterpret_cast<const float*>(v.data()), 3 * v.size());
  };
  if (atlas) {
    const SurfaceAtlas& a = *ilf.atlas;
    header["charts"] = a.charts.size();
    header["texels"] = a.texel_count();
    header["distant"] = {a.distant.width, a.distant.height};
    header["chart_layout"] =
        "p0, e1, e2, normal (f32 x3 each), surface i32, nu, nv, reserved u32, first u64; "
        "texels row-major over (u, v) in [0, 1]^2, u along e1";
    if (!a.glossy.empty())
      header["glossy_layout"] =
          "surface i32, kind u8 (1 dielectric, 2 conductor), reserved u8 x3, roughness f32, "
          "ior f32, f0 f32 x3";
    w.set_header(header);
    w.add_section("atlas_charts", std::as_bytes(std::span(a.charts)));
    w.add_section("atlas_radiance", floats(a.radiance));
    w.add_section("atlas_deviation", a.deviation);
    w.add_section("atlas_views", a.views);
    w.add_section("atlas_flags", a.flags);
    w.add_section("atlas_distant", floats(a.distant.pixels));
    if (!a.glossy.empty()) {
      w.add_section("atlas_glossy", std::as_bytes(std::span(a.glossy)));
      w.add_section("atlas_gloss", a.gloss);
    }
  } else {
    header["cells"] = cells;
    header["entries"] = l.entry_count;
    header["faces"] = {"-x", "+x", "-y", "+y", "-z", "+z"};
    header["entry_order"] = "face, cell row j, cell column i, direction row b, direction column a";
    header["direction_map"] =
        "equal-area concentric square -> hemisphere about the outward face normal";
    w.set_header(header);
    w.add_section("radiance", floats(ilf.table));
    w.add_section("hitmap", std::as_bytes(std::span(ilf.hits)));
  }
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
  if (version != 1 && version != kIlfLayoutVersion) {
    throw fail("ILF layout version " + version.dump() + ", this build reads versions 1 to " +
               std::to_string(kIlfLayoutVersion));
  }
  const nlohmann::json representation = h.value("representation", nlohmann::json("table"));
  if (representation != "table" && representation != "atlas")
    throw fail("header representation " + representation.dump() +
               " is neither \"table\" nor \"atlas\"");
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
  if (representation == "atlas") {
    ilf.atlas = std::make_shared<const SurfaceAtlas>(load_atlas(file, fail));
    return ilf;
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
