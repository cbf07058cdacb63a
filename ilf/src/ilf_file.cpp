#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/tilf_file.hpp>
#include <tilf/render/json_reader.hpp>

#include <algorithm>
#include <array>
#include <climits>
#include <cstdint>
#include <cstring>
#include <stdexcept>
#include <utility>

namespace tilf::ilf {
namespace {

nlohmann::json vec(const Vec3& v) {
  return {v.x, v.y, v.z};
}

std::string text_of(std::span<const std::byte> bytes) {
  return {reinterpret_cast<const char*>(bytes.data()), bytes.size()};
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
  try {
    const nlohmann::json& d = json_reader::JsonObject(file.header(), "").array("distant");
    if (d.size() != 2) json_reader::fail("distant", "must be [width, height]");
    a.distant.width = json_reader::read_integer<int>(d[0], "distant[0]", json_reader::kNonNegative);
    a.distant.height =
        json_reader::read_integer<int>(d[1], "distant[1]", json_reader::kNonNegative);
  } catch (const FieldError& e) {
    throw fail(std::string("header field ") + e.what());
  }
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

// The capture record in binary (docs/ilf-format.md, "The capture record"): its options, one
// row per probe, and the probes' mask runs one after the other.
struct CaptureOptionsRow {
  std::uint32_t views_per_entry = 0;
  float footprint_exponent = 0.0f;
  float light_margin_pixels = 0.0f;
  std::uint32_t reserved = 0;
};
static_assert(sizeof(CaptureOptionsRow) == 16);
struct CaptureProbeRow {
  std::array<float, 3> position{};
  std::array<float, 9> orientation{};  // column-major, probe frame → scene frame
  std::uint32_t width = 0, height = 0;
  std::uint64_t runs = 0;  // its runs in "capture_masks", after the previous probes'
};
static_assert(sizeof(CaptureProbeRow) == 64);

void add_capture(TilfWriter& w, const CaptureRecord& r) {
  check_capture_record(r);  // never write what load_ilf would refuse
  const CaptureOptionsRow options{static_cast<std::uint32_t>(r.views_per_entry),
                                  r.footprint_exponent, r.light_margin_pixels, 0};
  std::vector<CaptureProbeRow> rows;
  std::vector<std::uint32_t> runs;  // first, count, first, count, ...
  for (const CapturedProbe& p : r.probes) {
    CaptureProbeRow row;
    row.position = {p.position.x, p.position.y, p.position.z};
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k)
        row.orientation[3 * c + k] = p.orientation[c][k];
    row.width = static_cast<std::uint32_t>(p.width);
    row.height = static_cast<std::uint32_t>(p.height);
    row.runs = p.masked.size();
    rows.push_back(row);
    for (const PixelRun& run : p.masked)
      runs.insert(runs.end(), {run.first, run.count});
  }
  w.add_section("capture_options", std::as_bytes(std::span(&options, 1)));
  w.add_section("capture_probes", std::as_bytes(std::span(rows)));
  w.add_section("capture_masks", runs);
  if (r.light_state) {
    const std::string text = to_json(*r.light_state).dump();
    w.add_section("capture_light_state", std::as_bytes(std::span(text.data(), text.size())));
  }
}

// A u32 as an int, sizes past INT_MAX as INT_MAX (which check_capture_record refuses).
int clamped_int(std::uint32_t v) {
  return static_cast<int>(std::min<std::uint32_t>(v, INT_MAX));
}

// The probes' rows and their mask runs; the run counts checked against the runs the file holds
// before any is copied.
template <class Fail>
std::vector<CapturedProbe> load_captured_probes(const TilfFile& file, const Fail& fail) {
  const auto bytes = file.section("capture_probes");
  if (bytes.size() % sizeof(CaptureProbeRow) != 0)
    throw fail("section 'capture_probes' is not a whole number of 64-byte probe rows");
  const auto masks = file.typed<std::uint32_t>("capture_masks", ElementType::kU32);
  if (masks.size() % 2 != 0)
    throw fail("section 'capture_masks' holds an odd number of values, not (first, count) runs");
  const std::size_t runs = masks.size() / 2;
  const std::size_t count = bytes.size() / sizeof(CaptureProbeRow);
  if (count > kMaxCaptureProbes)
    throw fail("capture record: probes holds " + std::to_string(count) + ", at most " +
               std::to_string(kMaxCaptureProbes));
  std::vector<CapturedProbe> probes(count);
  std::size_t next = 0;  // the next probe's first run
  for (std::size_t i = 0; i < probes.size(); ++i) {
    CaptureProbeRow row;
    std::memcpy(&row, bytes.data() + i * sizeof row, sizeof row);
    CapturedProbe& p = probes[i];
    p.position = Vec3(row.position[0], row.position[1], row.position[2]);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k)
        p.orientation[c][k] = row.orientation[3 * c + k];
    p.width = clamped_int(row.width);
    p.height = clamped_int(row.height);
    if (row.runs > runs - next)
      throw fail("capture record: probes[" + std::to_string(i) + "].masked has " +
                 std::to_string(row.runs) + " runs, section 'capture_masks' only " +
                 std::to_string(runs - next) + " more");
    for (std::uint64_t r = 0; r < row.runs; ++r, ++next)
      p.masked.push_back({masks[2 * next], masks[2 * next + 1]});
  }
  if (next != runs)
    throw fail("section 'capture_masks' holds " + std::to_string(runs - next) +
               " runs no probe claims");
  return probes;
}

// The capture record's sections, every field checked (check_capture_record).
template <class Fail>
CaptureRecord load_capture(const TilfFile& file, const Fail& fail) {
  CaptureRecord r;
  const auto options = file.section("capture_options");
  if (options.size() != sizeof(CaptureOptionsRow))
    throw fail("section 'capture_options' must be 16 bytes, is " + std::to_string(options.size()));
  CaptureOptionsRow o;
  std::memcpy(&o, options.data(), sizeof o);
  if (o.reserved != 0) throw fail("section 'capture_options': reserved field is not zero");
  r.views_per_entry = clamped_int(o.views_per_entry);
  r.footprint_exponent = o.footprint_exponent;
  r.light_margin_pixels = o.light_margin_pixels;
  r.probes = load_captured_probes(file, fail);
  if (file.has_section("capture_light_state")) {
    try {
      r.light_state = read_light_state(parse_json(text_of(file.section("capture_light_state"))));
    } catch (const SceneError& e) {
      throw fail(std::string("section 'capture_light_state': ") + e.what());
    }
  }
  try {
    check_capture_record(r);
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  }
  return r;
}

}  // namespace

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
  if (!ilf.scene_path.empty()) header["scene_path"] = ilf.scene_path;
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
  add_capture(w, ilf.capture);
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
               std::to_string(kIlfLayoutVersion) +
               " only (version 3 keeps the capture record in typed sections, where earlier ones "
               "kept it in the provenance JSON): rebuild the ILF with `tilf ilf build`");
  }
  const nlohmann::json representation = h.value("representation", nlohmann::json());
  if (representation != "table" && representation != "atlas")
    throw fail("header representation " + representation.dump() +
               " is neither \"table\" nor \"atlas\"");
  Ilf ilf;
  try {
    Bounds3 region;
    const json_reader::JsonObject region_json(h.at("region"), "region");
    region.lo = region_json.vec3("min");
    region.hi = region_json.vec3("max");
    const json_reader::JsonObject header(h, "");
    ilf.layout = Layout::make(region, header.integer("face_res"), header.integer("dir_res"));
    ilf.scene_hash = h.value("scene_hash", "");
    if (h.contains("scene_path") && !h["scene_path"].is_string())
      throw fail("header field 'scene_path' must be a string");
    ilf.scene_path = h.value("scene_path", "");
    const nlohmann::json lights = parse_json(text_of(file.section("lights")));
    for (std::size_t i = 0; i < json_reader::read_array(lights, "lights").size(); ++i)
      ilf.lights.push_back(light_from_json(lights[i], json_reader::field_index("lights", i)));
    ilf.provenance = parse_json(text_of(file.section("provenance")));
  } catch (const nlohmann::json::exception& e) {
    throw fail(std::string("malformed header or light section: ") + e.what());
  } catch (const JsonError& e) {
    throw fail(std::string("malformed light or provenance section: ") + e.what());
  } catch (const FieldError& e) {
    throw fail(std::string("malformed header or light section: ") + e.what());
  } catch (const std::invalid_argument& e) {
    throw fail(e.what());
  }
  ilf.capture = load_capture(file, fail);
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
