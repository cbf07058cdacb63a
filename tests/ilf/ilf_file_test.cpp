#include <gtest/gtest.h>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/tilf_file.hpp>
#include <tilf/render/rng.hpp>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <span>

namespace tilf::ilf {
namespace {

Ilf random_ilf() {
  Bounds3 region;
  region.lo = Vec3(-1, 0, -2);
  region.hi = Vec3(1, 1, 2);
  Ilf ilf;
  ilf.layout = Layout::make(region, 6, 3);
  Rng rng(1, 1);
  for (std::size_t e = 0; e < ilf.layout.entry_count; ++e) {
    ilf.table.push_back(Rgb(rng.uniform(), rng.uniform() * 1e4f, rng.uniform() * 1e-5f));
    const bool light = e % 7 == 0;
    ilf.hits.push_back(HitRecord{
        rng.uniform() * 10, light ? -1 : int(e % 5), std::int16_t(light ? 0 : -1),
        light ? HitKind::Light : HitKind::Wall, std::uint8_t(e % 3 == 0 ? kHitFilled : 0)});
  }
  Light l;
  l.id = "spot";
  l.type = LightType::Spot;
  l.position = Vec3(0, 5.5f, 0);
  l.cone_angle = 0.5f;
  l.color = Rgb(1, 0.5f, 0.25f);
  ilf.lights.push_back(l);
  ilf.scene_hash = "0123456789abcdef";
  ilf.scene_path = "/rooms/studio/scene.json";
  ilf.provenance = {{"probes", 3}};
  // Two probes (8 x 4 and 16 x 8 pixels, the second turned a quarter about y), masked in
  // three runs, and the light state they were taken under.
  ilf.capture.probes = {{Vec3(0.25f, 0.5f, -1.0f), Mat3(1.0f), 8, 4, {{0, 3}, {10, 2}}},
                        {Vec3(-0.5f, 0.75f, 1.5f),
                         Mat3(Vec3(0, 0, -1), Vec3(0, 1, 0), Vec3(1, 0, 0)),
                         16,
                         8,
                         {{120, 8}}}};
  ilf.capture.views_per_entry = 3;
  ilf.capture.footprint_exponent = 6.5f;
  ilf.capture.light_margin_pixels = 0.375f;
  LightChange spot;
  spot.id = "spot";
  spot.intensity = 0.5f;
  spot.position = Vec3(0.1f, 5.4f, -0.3f);
  ilf.capture.light_state = LightState{{spot}};
  return ilf;
}

std::filesystem::path temp(const std::string& name) {
  return std::filesystem::path(testing::TempDir()) / name;
}

TEST(IlfFile, RoundTripIsBitIdentical) {
  const Ilf a = random_ilf();
  save_ilf(temp("a.tilf"), a);
  const Ilf b = load_ilf(temp("a.tilf"));
  EXPECT_TRUE(a.layout == b.layout);
  ASSERT_EQ(b.table.size(), a.table.size());
  EXPECT_EQ(std::memcmp(a.table.data(), b.table.data(), a.table.size() * sizeof(Rgb)), 0);
  EXPECT_EQ(std::memcmp(a.hits.data(), b.hits.data(), a.hits.size() * sizeof(HitRecord)), 0);
  ASSERT_EQ(b.lights.size(), 1u);
  EXPECT_EQ(b.lights[0].id, "spot");
  EXPECT_EQ(b.lights[0].type, LightType::Spot);
  EXPECT_EQ(b.lights[0].color, a.lights[0].color);
  EXPECT_EQ(b.lights[0].cone_angle, a.lights[0].cone_angle);
  EXPECT_EQ(b.scene_hash, a.scene_hash);
  EXPECT_EQ(b.scene_path, a.scene_path);
  EXPECT_EQ(b.provenance, a.provenance);
  ASSERT_EQ(b.capture.probes.size(), a.capture.probes.size());
  for (std::size_t i = 0; i < a.capture.probes.size(); ++i)
    EXPECT_TRUE(b.capture.probes[i] == a.capture.probes[i]) << i;
  EXPECT_EQ(b.capture.views_per_entry, a.capture.views_per_entry);
  EXPECT_EQ(b.capture.footprint_exponent, a.capture.footprint_exponent);
  EXPECT_EQ(b.capture.light_margin_pixels, a.capture.light_margin_pixels);
  ASSERT_TRUE(b.capture.light_state);
  EXPECT_EQ(to_json(*b.capture.light_state), to_json(*a.capture.light_state));
  // Saving what was loaded gives the same bytes.
  save_ilf(temp("b.tilf"), b);
  std::ifstream fa(temp("a.tilf"), std::ios::binary), fb(temp("b.tilf"), std::ios::binary);
  const std::string sa((std::istreambuf_iterator<char>(fa)), {}),
      sb((std::istreambuf_iterator<char>(fb)), {});
  EXPECT_EQ(sa, sb);
}

std::string load_error(const std::filesystem::path& p) {
  try {
    load_ilf(p);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(IlfFile, TruncatedCorruptedAndForeignFilesFailClearly) {
  save_ilf(temp("c.tilf"), random_ilf());
  std::ifstream in(temp("c.tilf"), std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  const auto write = [&](const std::string& name, const std::string& data) {
    std::ofstream(temp(name), std::ios::binary) << data;
    return temp(name);
  };
  EXPECT_NE(load_error(write("t.tilf", bytes.substr(0, bytes.size() / 2))).find("truncated"),
            std::string::npos);
  std::string flipped = bytes;
  flipped[bytes.size() - 10] ^= 0x40;  // inside the last section
  EXPECT_NE(load_error(write("f.tilf", flipped)).find("checksum"), std::string::npos);
  EXPECT_NE(load_error(temp("missing.tilf")).find("missing.tilf"), std::string::npos);
  EXPECT_FALSE(load_error(write("x.tilf", "hello")).empty());
}

// A hit record's flags hold only the bits this version knows.
TEST(IlfFile, UnknownHitFlagsAreRejected) {
  Ilf ilf = random_ilf();
  ilf.hits[1].flags = 0x80;
  save_ilf(temp("flags.tilf"), ilf);
  EXPECT_NE(load_error(temp("flags.tilf")).find("hitmap"), std::string::npos);
}

TEST(IlfFile, OtherContainerContentIsRejected) {
  TilfWriter w;
  w.set_header({{"format", "something-else"}});
  w.write(temp("other.tilf"));
  EXPECT_NE(load_error(temp("other.tilf")).find("not an ILF database"), std::string::npos);
  TilfWriter v;
  v.set_header({{"format", kIlfFormat}, {"layout_version", 99}});
  v.write(temp("v99.tilf"));
  EXPECT_NE(load_error(temp("v99.tilf")).find("layout version 99"), std::string::npos);
}

// Found by tests/fuzz (tilf): header numbers beyond int (face_res 1e10, dir_res -3e9,
// layout_version 1e10) were converted with undefined behaviour (UBSan: "1e+10 is outside the
// range of representable values of type 'int'"); a format of the wrong type escaped as
// json::type_error. Each is now a runtime_error naming the field; the file is otherwise valid.
TEST(IlfFile, HeaderNumbersBeyondIntAreRejected) {
  save_ilf(temp("good.tilf"), random_ilf());
  const TilfFile good = TilfFile::open(temp("good.tilf"));
  const auto with = [&](const std::string& key, const nlohmann::json& value) {
    nlohmann::json header = good.header();
    header[key] = value;
    TilfWriter w;
    w.set_header(header);
    for (const TilfSection& s : good.sections())
      w.add_section(s.name, good.section(s.name), s.type);
    const auto path = temp("bad-" + key + ".tilf");
    w.write(path);
    return load_error(path);
  };
  EXPECT_NE(with("face_res", 1e10).find("face_res"), std::string::npos);
  EXPECT_NE(with("dir_res", -3e9).find("dir_res"), std::string::npos);
  EXPECT_NE(with("face_res", 6.5).find("face_res"), std::string::npos);
  EXPECT_NE(with("layout_version", 1e10).find("layout version 1"), std::string::npos);
  EXPECT_NE(with("format", 7).find("not an ILF database"), std::string::npos);
  EXPECT_NE(with("entries", 1e30).find("entry count"), std::string::npos);
  EXPECT_EQ(with("face_res", 6), "");  // the same file rewritten: still loads
}

// The good file with section `name` replaced by data (of element type `type`), or dropped when
// data is empty and type is kRaw; the error load_ilf gives, "" if it loads.
template <class Data>
std::string with_section(const std::string& name, const Data& data,
                         ElementType type = element_type_v<std::ranges::range_value_t<Data>>,
                         const nlohmann::json& header_patch = nlohmann::json::object()) {
  save_ilf(temp("capture-good.tilf"), random_ilf());
  const TilfFile good = TilfFile::open(temp("capture-good.tilf"));
  nlohmann::json header = good.header();
  header.update(header_patch);
  TilfWriter w;
  w.set_header(header);
  bool replaced = false;
  for (const TilfSection& s : good.sections()) {
    if (s.name != name) {
      w.add_section(s.name, good.section(s.name), s.type);
    } else if (!std::ranges::empty(data) || type != ElementType::kRaw) {
      w.add_section(s.name, data, type);
      replaced = true;
    }
  }
  if (!replaced && !std::ranges::empty(data)) w.add_section(name, data, type);
  const auto path = temp("capture-bad.tilf");
  w.write(path);
  return load_error(path);
}

// The probe rows of random_ilf() as written (64 bytes each: position, orientation, width,
// height, run count), for editing one field.
std::vector<std::byte> probe_rows() {
  save_ilf(temp("rows.tilf"), random_ilf());
  const TilfFile file = TilfFile::open(temp("rows.tilf"));
  const auto bytes = file.section("capture_probes");
  return {bytes.begin(), bytes.end()};
}
template <class T>
void put(std::vector<std::byte>& rows, std::size_t probe, std::size_t offset, T value) {
  std::memcpy(rows.data() + 64 * probe + offset, &value, sizeof value);
}

void expect_error(const std::string& error, const std::vector<std::string>& words) {
  EXPECT_FALSE(error.empty()) << "accepted";
  for (const std::string& w : words)
    EXPECT_NE(error.find(w), std::string::npos) << "'" << w << "' not in: " << error;
}

// A light model out of reach of a float, not a number, or of an unknown type is refused
// naming its field; the saved one loads (nlohmann's get<float> of 1e300 was undefined).
TEST(IlfFile, HostileLightModelsAreRejectedNamingTheField) {
  const auto with_light = [](const std::string& key, const nlohmann::json& value) {
    nlohmann::json light = light_to_json(random_ilf().lights.at(0));
    light[key] = value;
    const std::string text = nlohmann::json::array({light}).dump();
    return with_section("lights", std::as_bytes(std::span(text.data(), text.size())),
                        ElementType::kRaw);
  };
  expect_error(with_light("radius", 1e300), {"lights[0].radius", "single-precision range"});
  expect_error(with_light("emission", nlohmann::json::array({1, "a", 2})),
               {"lights[0].emission[1]", "must be a number"});
  expect_error(with_light("type", "laser"), {"lights[0].type", "unknown light type 'laser'"});
  expect_error(with_light("on", 1), {"lights[0].on"});
  EXPECT_EQ(with_light("radius", 0.25), "");
  expect_error(with_section("capture_probes", probe_rows(), ElementType::kRaw,
                            {{"region", {{"min", {0, 0, 0}}, {"max", {1e300, 1, 1}}}}}),
               {"region.max[0]"});
}

// Mask runs are (first, count) u32 pairs, probe after probe (random_ilf: probe 0 of 32 pixels
// has runs (0, 3) and (10, 2), probe 1 of 128 pixels (120, 8)). Each hostile form is refused
// naming the field, and nothing is returned.
TEST(IlfFile, HostileMaskRunsAreRejectedNamingTheField) {
  using Runs = std::vector<std::uint32_t>;
  EXPECT_EQ(with_section("capture_masks", Runs{0, 3, 10, 2, 120, 8}), "");  // as written
  expect_error(with_section("capture_masks", Runs{0, 3, 10, 2, 120}), {"capture_masks", "odd"});
  expect_error(with_section("capture_masks", Runs{0, 3, 30, 5, 120, 8}),
               {"probes[0].masked[1]", "past the probe's 32"});
  expect_error(with_section("capture_masks", Runs{0, 4294967295u, 10, 2, 120, 8}),
               {"probes[0].masked[0]", "past"});  // first + count beyond u32: no wrap-around
  expect_error(with_section("capture_masks", Runs{0, 3, 10, 0, 120, 8}),
               {"probes[0].masked[1]", "count 0"});
  expect_error(with_section("capture_masks", Runs{0, 3, 2, 2, 120, 8}),
               {"probes[0].masked[1]", "sorted and disjoint"});  // overlapping
  expect_error(with_section("capture_masks", Runs{10, 2, 0, 3, 120, 8}),
               {"probes[0].masked[1]", "sorted and disjoint"});  // unsorted
  expect_error(with_section("capture_masks", Runs{0, 3, 10, 2, 120, 8, 200, 1}),
               {"capture_masks", "no probe claims"});
  // Not integers: the container refuses to read f32 elements as u32.
  expect_error(with_section("capture_masks", std::vector<float>{0, 3.5f, 10, 2, 120, 8}),
               {"capture_masks", "f32"});
  expect_error(with_section("capture_masks", Runs{}, ElementType::kRaw), {"capture_masks"});
  // A probe claiming 10^12 runs: refused before anything is allocated for them.
  std::vector<std::byte> rows = probe_rows();
  put(rows, 0, 56, std::uint64_t{1'000'000'000'000});
  expect_error(with_section("capture_probes", rows, ElementType::kRaw),
               {"probes[0].masked", "1000000000000 runs"});
  // Probe 0 claiming none: probe 1 takes (0, 3), and two runs are left that no probe claims.
  rows = probe_rows();
  put(rows, 0, 56, std::uint64_t{0});
  expect_error(with_section("capture_probes", rows, ElementType::kRaw),
               {"capture_masks", "2 runs no probe claims"});
}

TEST(IlfFile, HostileProbeRowsAndOptionsAreRejectedNamingTheField) {
  std::vector<std::byte> rows = probe_rows();
  put(rows, 1, 4, std::numeric_limits<float>::quiet_NaN());  // position.y
  expect_error(with_section("capture_probes", rows, ElementType::kRaw), {"probes[1].position"});
  rows = probe_rows();
  put(rows, 0, 12, 0.0f);  // orientation column 0 zero: no rotation
  expect_error(with_section("capture_probes", rows, ElementType::kRaw), {"probes[0].orientation"});
  rows = probe_rows();
  put(rows, 0, 48, std::uint32_t{9});  // width 9 of height 4
  expect_error(with_section("capture_probes", rows, ElementType::kRaw), {"probes[0].width/height"});
  rows = probe_rows();
  put(rows, 1, 48, std::uint32_t{4'000'000'000u});  // beyond int
  put(rows, 1, 52, std::uint32_t{2'000'000'000u});
  expect_error(with_section("capture_probes", rows, ElementType::kRaw), {"probes[1].width/height"});
  rows.resize(rows.size() - 1);
  expect_error(with_section("capture_probes", rows, ElementType::kRaw), {"capture_probes"});

  const auto options = [](std::uint32_t views, float exponent, float margin,
                          std::uint32_t reserved = 0) {
    std::vector<std::byte> b(16);
    std::memcpy(b.data(), &views, 4);
    std::memcpy(b.data() + 4, &exponent, 4);
    std::memcpy(b.data() + 8, &margin, 4);
    std::memcpy(b.data() + 12, &reserved, 4);
    return b;
  };
  EXPECT_EQ(with_section("capture_options", options(3, 6.5f, 0.375f), ElementType::kRaw), "");
  expect_error(with_section("capture_options", options(0, 6.5f, 0.375f), ElementType::kRaw),
               {"views_per_entry"});
  expect_error(
      with_section("capture_options", options(4'000'000'000u, 6.5f, 0.375f), ElementType::kRaw),
      {"views_per_entry"});
  expect_error(with_section("capture_options", options(3, INFINITY, 0.375f), ElementType::kRaw),
               {"footprint_exponent"});
  expect_error(with_section("capture_options", options(3, 6.5f, NAN), ElementType::kRaw),
               {"light_margin_pixels"});
  expect_error(with_section("capture_options", options(3, 6.5f, 0.375f, 1), ElementType::kRaw),
               {"capture_options", "reserved"});
  const std::string state = R"({"lights": [{"id": "spot", "intensity": -1}]})";
  expect_error(with_section("capture_light_state", std::span(state.data(), state.size())),
               {"capture_light_state", "lights[0].intensity"});
  expect_error(with_section("capture_options", std::vector<std::byte>{}, ElementType::kRaw),
               {"no section 'capture_options'"});
}

// A file of an earlier layout (its capture record in the provenance JSON) is refused, saying
// what to do; there is no reading of it "as before".
TEST(IlfFile, EarlierLayoutsAreRefusedWithAClearMessage) {
  for (const int version : {1, 2}) {
    const std::string error = with_section("capture_options", std::vector<std::byte>{},
                                           ElementType::kRaw, {{"layout_version", version}});
    expect_error(error,
                 {"layout version " + std::to_string(version), "reads version 3 only", "rebuild"});
  }
}

}  // namespace
}  // namespace tilf::ilf
