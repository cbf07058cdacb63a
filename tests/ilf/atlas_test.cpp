// The surface atlas: its build (charts, texel sizes, fusion, holes), lookups, the .tilf section
// and DCP reading it, on a small captured simple-room.
#include <gtest/gtest.h>
#include <tilf/ilf/atlas_build.hpp>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/render/light_state.hpp>

#include <filesystem>
#include <memory>

#include "probe_fixture.hpp"

namespace tilf::ilf {
namespace {

struct AtlasRoom {
  test::RoomProbes room{"simple-room", {32, 16, 64, 1}};
  std::vector<LightProbe> probes = room.grid({2, 1, 2});
};

const AtlasRoom& atlas_room() {
  static const AtlasRoom r;
  return r;
}

BuildOptions atlas_options() {
  BuildOptions o;
  o.representation = Representation::Atlas;
  return o;
}

std::shared_ptr<const Ilf> atlas_ilf() {
  static const auto ilf =
      std::make_shared<const Ilf>(build_ilf(atlas_room().probes, atlas_room().room.scene,
                                            atlas_room().room.scene.lights, atlas_options()));
  return ilf;
}

std::filesystem::path atlas_temp(const std::string& name) {
  return std::filesystem::path(testing::TempDir()) / name;
}

// Writes ilf as is (save_ilf writes what it is given: the reader must judge) and reads it
// back: the reader's error, or "loaded".
std::string saved_and_loaded(const Ilf& ilf, const std::string& name) {
  const auto path = atlas_temp(name);
  save_ilf(path, ilf);
  try {
    (void)load_ilf(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "loaded";
}

TEST(AtlasBuild, TexelsFollowTheProbesFootprintAndCoverTheRoom) {
  AtlasReport report;
  const AtlasRoom& r = atlas_room();
  Progress progress;
  AtlasOptions options;
  options.progress = &progress;
  const SurfaceAtlas atlas =
      build_surface_atlas(r.probes, r.room.scene, r.room.scene.lights, options, &report);
  EXPECT_EQ(report.charts, atlas.charts.size());
  EXPECT_EQ(report.texels, atlas.texel_count());
  // The fusing pass counts every texel, once (no glossy surface here: one pass).
  EXPECT_EQ(progress.total(), atlas.texel_count());
  EXPECT_EQ(progress.done(), progress.total());
  // 32x16 probes see a wall 1 m away through 20 cm pixels, so texels near the probes are
  // about 10 cm, the far walls' coarser, capped at max_texel.
  EXPECT_LT(report.texel_min, 0.15f);
  EXPECT_GT(report.texel_max, 2.0f * report.texel_min);
  EXPECT_LE(report.texel_max, AtlasOptions{}.max_texel * 1.0001f);
  // Nearly every texel is measured: the room is a box, the probes see all of it but the
  // ceiling behind the spot.
  EXPECT_GT(report.measured, report.read_texels * 95 / 100);
  for (std::size_t t = 0; t < atlas.texel_count(); ++t) {
    ASSERT_TRUE(is_finite(atlas.radiance[t])) << t;
    ASSERT_GE(atlas.radiance[t].r, 0.0f) << t;
  }
  // Every chart is no longer than the chart edge and its texels no wider than max_texel.
  for (const AtlasChart& c : atlas.charts) {
    EXPECT_LE(glm::length(c.e1), 1.0001f);
    EXPECT_LE(glm::length(c.e1) / (c.nu - 1), AtlasOptions{}.max_texel * 1.0001f);
  }
}

TEST(AtlasBuild, MaxTexelsCoarsensEverywhere) {
  const AtlasRoom& r = atlas_room();
  AtlasOptions o;
  o.max_texels = 20000;
  AtlasReport report;
  const SurfaceAtlas atlas =
      build_surface_atlas(r.probes, r.room.scene, r.room.scene.lights, o, &report);
  EXPECT_LE(atlas.texel_count(), 20000u);
  EXPECT_GT(atlas.texel_count(), 10000u);
}

// At a probe's own position the atlas reads each wall point from the sharpest probes that saw
// it: against a path trace there (512 spp) it is as close as the probe itself.
TEST(AtlasLookup, AtAProbeItMatchesAPathTraceThere) {
  const AtlasRoom& r = atlas_room();
  const Ilf& ilf = *atlas_ilf();
  const test::RoomProbes truth("simple-room", {32, 16, 512, 9});
  for (const LightProbe& p : r.probes) {
    const LightProbe gt = truth.probe(p.position, static_cast<std::uint64_t>(p.id));
    const Image slice = slice_at(ilf, p.position, p.image.width, p.image.height, false);
    const auto keep = test::indirect_mask(r.room.scene, p.position, p.image.width, p.image.height);
    const ErrorMetrics atlas = test::compare_masked(slice, gt.image, keep);
    const ErrorMetrics probe = test::compare_masked(p.image, gt.image, keep);
    std::printf("probe %d: NRMSE atlas %.3f, the probe itself %.3f\n", p.id, atlas.nrmse_luma,
                probe.nrmse_luma);
    EXPECT_LT(atlas.nrmse_luma, 1.2f * probe.nrmse_luma + 0.02f) << p.id;
  }
}

TEST(AtlasLookup, NonFiniteQueriesAndMissesGiveFiniteValues) {
  const Ilf& ilf = *atlas_ilf();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  EXPECT_EQ(ilf.lookup(Vec3(nan, 1, 0), Vec3(0, 1, 0)), Rgb(0.0f));
  EXPECT_EQ(ilf.lookup(Vec3(0, 1, 0), Vec3(inf, 0, 0)), Rgb(0.0f));
  // From outside the room every ray misses the walls' fronts or hits their backs: finite.
  const Rgb outside = ilf.lookup(Vec3(0, 100, 0), Vec3(0, 1, 0));
  EXPECT_TRUE(is_finite(outside));
  // With lights: looking straight at the spot gives its emission.
  const Vec3 at(0, 1.25f, 0);
  const Rgb lamp = ilf.lookup(at, Vec3(0, 1, 0), true);
  EXPECT_GT(luminance(lamp), 100.0f * luminance(ilf.lookup(at, Vec3(0, 1, 0), false)));
}

TEST(AtlasBuild, DegenerateAndNonFiniteTrianglesGetNoCharts) {
  const AtlasRoom& r = atlas_room();
  Scene room = r.room.scene;
  const std::size_t before =
      build_surface_atlas(r.probes, room, room.lights, AtlasOptions{}).charts.size();
  Surface bad;
  bad.name = "degenerate";
  bad.mesh.positions = {Vec3(0, 1, 0), Vec3(1, 1, 0), Vec3(2, 1, 0),
                        Vec3(std::numeric_limits<float>::quiet_NaN(), 1, 0), Vec3(0, 1, 1)};
  bad.mesh.indices = {{0, 1, 2}, {0, 3, 4}, {0, 0, 4}};  // a line, a NaN corner, a repeat
  room.surfaces.push_back(bad);
  const SurfaceAtlas atlas = build_surface_atlas(r.probes, room, room.lights, AtlasOptions{});
  EXPECT_EQ(atlas.charts.size(), before);
}

// A box standing just above the floor: no probe sees its underside, whose texels are filled
// from the rest of its surface and flagged.
TEST(AtlasBuild, TexelsNoProbeSeesAreFilledAndFlagged) {
  const AtlasRoom& r = atlas_room();
  Scene room = r.room.scene;
  Surface box;
  box.name = "box";
  box.mesh = make_box(Vec3(-0.4f, 0.02f, -0.4f), Vec3(0.4f, 0.6f, 0.4f));
  box.material = room.surfaces.front().material;
  room.surfaces.push_back(box);
  const int box_index = static_cast<int>(room.surfaces.size()) - 1;
  const SurfaceAtlas atlas = build_surface_atlas(r.probes, room, room.lights, AtlasOptions{});
  std::size_t under = 0, filled = 0;
  for (const AtlasChart& c : atlas.charts) {
    if (c.surface != box_index || c.p0.y > 0.03f || (c.p0 + c.e1).y > 0.03f ||
        (c.p0 + c.e2).y > 0.03f)
      continue;
    for (std::uint64_t t = c.first; t < c.first + std::uint64_t{c.nu} * c.nv; ++t) {
      if ((atlas.flags[t] & kTexelRead) == 0) continue;
      ++under;
      filled += (atlas.flags[t] & kTexelFilled) != 0;
      EXPECT_EQ(atlas.flags[t] & kTexelMeasured, 0) << t;
      EXPECT_TRUE(is_finite(atlas.radiance[t]));
    }
  }
  EXPECT_GT(under, 0u);
  EXPECT_EQ(filled, under);
}

TEST(AtlasFile, RoundTripIsBitIdenticalAndTheShippedTableLoads) {
  const Ilf& ilf = *atlas_ilf();
  const auto path = atlas_temp("atlas.tilf");
  save_ilf(path, ilf);
  const Ilf back = load_ilf(path);
  ASSERT_NE(back.atlas, nullptr);
  EXPECT_TRUE(back.table.empty());
  const SurfaceAtlas& a = *ilf.atlas;
  const SurfaceAtlas& b = *back.atlas;
  ASSERT_EQ(a.charts.size(), b.charts.size());
  EXPECT_EQ(std::memcmp(a.charts.data(), b.charts.data(), a.charts.size() * sizeof(AtlasChart)), 0);
  EXPECT_EQ(a.radiance, b.radiance);
  EXPECT_EQ(a.flags, b.flags);
  EXPECT_EQ(a.views, b.views);
  EXPECT_EQ(a.deviation, b.deviation);
  EXPECT_EQ(a.distant.pixels, b.distant.pixels);
  for (int k = 0; k < 64; ++k) {
    const Vec3 d = glm::normalize(Vec3(std::sin(k * 0.7f), std::cos(k * 1.3f), std::sin(k * 2.1f)));
    EXPECT_EQ(ilf.lookup(Vec3(0.3f, 1.2f, -0.4f), d), back.lookup(Vec3(0.3f, 1.2f, -0.4f), d));
  }
  // The shipped table (the fuzz corpus's studio) reads as a table.
  const Ilf table =
      load_ilf(std::filesystem::path(TILF_SOURCE_DIR) / "tests/fuzz/corpus/tilf/studio-2x2x2.tilf");
  EXPECT_EQ(table.atlas, nullptr);
  EXPECT_EQ(table.table.size(), table.layout.entry_count);
}

TEST(AtlasFile, InconsistentChartsAreRejectedNamingThem) {
  const auto one_chart = [] {
    Ilf ilf;
    Bounds3 region;
    region.lo = Vec3(-1, 0, -1);
    region.hi = Vec3(1, 1, 1);
    ilf.layout = Layout::make(region, 2, 2);
    auto a = std::make_shared<SurfaceAtlas>();
    AtlasChart c;
    c.nu = 2, c.nv = 2;  // the smallest chart: its three corners (and a fourth, unread)
    a->charts = {c};
    a->radiance.assign(4, Rgb(0.5f));
    a->deviation.assign(4, 0.0f);
    a->views.assign(4, 1);
    a->flags.assign(4, kTexelRead | kTexelMeasured);
    a->distant = Image(4, 2);
    return std::pair{ilf, a};
  };
  const auto load_error = [&](const auto& mutate) {
    auto [ilf, a] = one_chart();
    mutate(*a);
    ilf.atlas = a;
    return saved_and_loaded(ilf, "bad-atlas.tilf");
  };
  EXPECT_EQ(load_error([](SurfaceAtlas&) {}), "loaded");
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.charts[0].nu = 1; }).find("chart 0"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.charts[0].first = 1; }).find("chart 0"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.charts[0].p0.x = NAN; }).find("chart 0"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.radiance.pop_back(); }).find("texel"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.radiance[1].g = INFINITY; }).find("atlas_radiance"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.flags[2] = 0x80; }).find("flags"),
            std::string::npos);
}

LightState atlas_state(const nlohmann::json& j, const Dcp& dcp) {
  return parse_light_state(j, dcp.lights_scene());
}

DcpOptions atlas_dcp_options() {
  DcpOptions o;
  o.upoints = 512;
  return o;
}

// DCP reads the atlas's texels as it reads table entries: the captured state gives the
// capture back, sharpened within bounds, an intensity change scales every texel exactly, a move
// stays finite.
TEST(AtlasDcp, CapturedStateSharpensTheAtlasWithinBoundsAndARescaleScalesIt) {
  const auto ilf = atlas_ilf();
  const Scene& room = atlas_room().room.scene;
  Dcp dcp(ilf, room, current_light_state(room), atlas_dcp_options());
  EXPECT_GT(dcp.precompute_report().linked_entries, ilf->atlas->texel_count() / 2);
  // At the captured state a texel is the capture's value, sharpened by at most the model's
  // ratio cap (Snapshot::entry); most keep it as it is.
  const Snapshot captured = dcp.snapshot();
  const Ilf same = captured.materialize();
  ASSERT_NE(same.atlas, nullptr);
  std::size_t measured = 0, kept = 0;
  for (std::size_t t = 0; t < ilf->atlas->texel_count(); ++t) {
    if (!ilf->measured_sample(t)) continue;
    ++measured;
    const Rgb was = ilf->sample(t), now = same.atlas->radiance[t];
    kept += max_component(glm::abs(now - was)) <= 1e-4f * max_component(was);
    for (int c = 0; c < 3; ++c) {
      EXPECT_LE(now[c], 4.0f * was[c] + 1e-6f) << t;
      EXPECT_GE(now[c], 0.25f * was[c] - 1e-6f) << t;
    }
  }
  EXPECT_GT(kept, measured / 4);
  EXPECT_LT(kept, measured);

  // The room's only light at twice its intensity: every texel twice as bright.
  const float intensity = room.lights.front().intensity;
  ASSERT_EQ(room.lights.size(), 1u);
  dcp.apply(atlas_state({{"lights", {{{"id", "spot"}, {"intensity", 2.0f * intensity}}}}}, dcp));
  const Snapshot doubled = dcp.snapshot();
  for (int k = 0; k < 32; ++k) {
    const Vec3 d =
        glm::normalize(Vec3(std::sin(k * 0.9f), -0.2f + std::cos(k * 1.7f), std::cos(k * 0.4f)));
    const Vec3 at(0.5f, 1.0f, -0.5f);
    const Rgb before = captured.lookup(at, d);
    EXPECT_NEAR(luminance(doubled.lookup(at, d)), 2.0f * luminance(before),
                2e-3f * luminance(before) + 1e-6f)
        << k;
  }

  dcp.apply(atlas_state({{"lights", {{{"id", "spot"}, {"position", {2.5, 5.5, -2.0}}}}}}, dcp));
  const Ilf moved = dcp.snapshot().materialize();
  for (const Rgb& v : moved.atlas->radiance)
    ASSERT_TRUE(is_finite(v) && v.r >= 0.0f && v.g >= 0.0f && v.b >= 0.0f);
}

TEST(AtlasDcp, AMaterialisedSnapshotAgreesWithTheLazyOneEntryForEntry) {
  // Frames render from the materialised snapshot (IlfObjectRenderer, the service), the CLI's
  // slices and DCP's own checks read the lazy one: both must be the same light.
  const auto ilf = atlas_ilf();
  const Scene& room = atlas_room().room.scene;
  Dcp dcp(ilf, room, current_light_state(room), atlas_dcp_options());
  dcp.apply(atlas_state(
      {{"lights", {{{"id", "spot"}, {"position", {1.5, 5.0, -1.0}}, {"intensity", 0.6}}}}}, dcp));
  const Snapshot lazy = dcp.snapshot();
  const Ilf table = lazy.materialize();
  for (std::size_t t = 0; t < ilf->sample_count(); ++t)
    if (ilf->atlas->flags[t] & kTexelRead) {
      ASSERT_EQ(table.sample(t), lazy.entry(t)) << t;
    }
  for (int k = 0; k < 256; ++k) {
    const Vec3 d =
        glm::normalize(Vec3(std::sin(k * 0.37f), std::cos(k * 0.91f), std::sin(k * 1.3f)));
    const Ray ray{Vec3(0.4f * std::sin(k * 0.2f), 1.2f, -0.3f), d};
    ASSERT_EQ(table.radiance(ray), lazy.radiance(ray)) << k;
  }
}

// glossy-room: simple-room with a plastic floor of roughness 0.1, captured coarsely, its lights
// extracted from the probes (SLF) as the service's build does.
struct GlossyRoom {
  test::RoomProbes room{"glossy-room", {64, 32, 16, 1}};
  StaticIlf built = build_static_ilf(room.grid({6, 2, 6}), room.scene, atlas_options());
};

const GlossyRoom& glossy_room() {
  static const GlossyRoom r;
  return r;
}

// A floor point y, a viewpoint where the floor mirrors the spot at (0, 5.5, 0) towards it,
// and one the same distance away on the other side.
constexpr Vec3 kFloorPoint(1.0f, 0.0f, 0.5f);
Vec3 mirror_view(const Vec3& spot) {
  const Vec3 up = spot - kFloorPoint;  // reflected in the floor: (x, −y, z) → seen from above
  const Vec3 d = glm::normalize(Vec3(-up.x, up.y, -up.z));
  return kFloorPoint + (1.2f / d.y) * d;
}

TEST(AtlasGloss, AGlossyFloorKeepsItsLobeALambertianRoomNone) {
  EXPECT_TRUE(atlas_ilf()->atlas->glossy.empty());
  EXPECT_TRUE(atlas_ilf()->atlas->gloss.empty());

  const GlossyRoom& g = glossy_room();
  const Ilf& ilf = g.built.ilf;
  ASSERT_NE(ilf.atlas, nullptr);
  const SurfaceAtlas& a = *ilf.atlas;
  ASSERT_EQ(a.glossy.size(), 1u);
  EXPECT_EQ(g.room.scene.surfaces[a.glossy[0].surface].name, "floor");
  EXPECT_NEAR(a.glossy[0].roughness, 0.1f, 1e-6f);
  ASSERT_EQ(a.gloss.size(), a.texel_count());
  // SLF saw the spot's highlight in the floor too, and triangulated it below the floor: that
  // is the spot's reflection, which the lobe draws, not a second lamp.
  ASSERT_EQ(ilf.lights.size(), 1u);
  EXPECT_EQ(ilf.lights[0].id, "spot");

  // The same floor point, seen where it mirrors the spot and from the other side: the lobe
  // makes the first brighter; the texel alone is the same from both.
  const Vec3 spot = ilf.lights[0].position;
  const Vec3 a_view = mirror_view(spot);
  const Vec3 b_view = kFloorPoint + (a_view - kFloorPoint) * Vec3(-1, 1, -1);
  const auto towards = [](const Vec3& from) { return glm::normalize(kFloorPoint - from); };
  const Rgb bright = ilf.lookup(a_view, towards(a_view), false);
  const Rgb plain = ilf.lookup(b_view, towards(b_view), false);
  const auto hit_a = a.trace(a_view, towards(a_view));
  const auto hit_b = a.trace(b_view, towards(b_view));
  ASSERT_TRUE(hit_a && hit_b);
  EXPECT_NEAR(luminance(a.read(*hit_a)), luminance(a.read(*hit_b)),
              0.25f * luminance(a.read(*hit_a)));
  EXPECT_GT(luminance(bright), 1.5f * luminance(plain));
  const auto terms = a.gloss_terms(hit_a->chart, hit_a->point, towards(a_view), ilf.lights);
  ASSERT_TRUE(terms);
  EXPECT_GT(luminance(terms->lights), 0.0f);
  EXPECT_GT(luminance(terms->albedo), 0.0f);
  // Against a path trace at the mirror viewpoint, averaged over the directions around the
  // highlight (the truth's pixel is 11 degrees wide): the lobe brings the lookup nearer.
  const LightProbe truth = g.room.probe(a_view, 900, 5);
  const Rgb seen = truth.radiance(towards(a_view));
  const float with_lobe = std::abs(luminance(bright) - luminance(seen));
  const float without = std::abs(luminance(a.read(*hit_a)) - luminance(seen));
  std::printf("glossy floor at the spot's mirror point: truth %.4f, atlas %.4f (no lobe %.4f)\n",
              luminance(seen), luminance(bright), luminance(a.read(*hit_a)));
  EXPECT_LT(with_lobe, without);
}

TEST(AtlasGloss, TheHighlightFollowsAMovedLampAndSurvivesTheFile) {
  const GlossyRoom& g = glossy_room();
  const auto ilf = std::make_shared<const Ilf>(g.built.ilf);
  const Scene& room = g.room.scene;
  DcpOptions options = atlas_dcp_options();
  options.view_subsamples = 2;  // the highlight is the lobe's, not the views' blur
  Dcp dcp(ilf, room, current_light_state(room), options);
  // Still within the spot's 15-degree half-angle of the floor point, 20 degrees round it.
  const Vec3 moved_to(1.0f, 5.5f, -0.7f);
  dcp.apply(atlas_state({{"lights", {{{"id", "spot"}, {"position", {1.0, 5.5, -0.7}}}}}}, dcp));
  const Snapshot after = dcp.snapshot();
  const auto towards = [](const Vec3& from) { return glm::normalize(kFloorPoint - from); };
  const Vec3 old_view = mirror_view(ilf->lights[0].position);
  const Vec3 new_view = mirror_view(moved_to);
  // Before, the old mirror viewpoint sees the highlight; after, the new one does.
  const float old_before = luminance(ilf->lookup(old_view, towards(old_view), false));
  const float old_after = luminance(after.lookup(old_view, towards(old_view), false));
  const float new_after = luminance(after.lookup(new_view, towards(new_view), false));
  std::printf("glossy floor point after a move: old mirror view %.4f -> %.4f, new one %.4f\n",
              old_before, old_after, new_after);
  EXPECT_LT(old_after, 0.8f * old_before);
  EXPECT_GT(new_after, 1.5f * old_after);

  const auto path = atlas_temp("glossy.tilf");
  save_ilf(path, *ilf);
  const Ilf back = load_ilf(path);
  ASSERT_NE(back.atlas, nullptr);
  EXPECT_EQ(back.atlas->gloss, ilf->atlas->gloss);
  ASSERT_EQ(back.atlas->glossy.size(), 1u);
  EXPECT_EQ(std::memcmp(back.atlas->glossy.data(), ilf->atlas->glossy.data(), sizeof(AtlasGloss)),
            0);
  EXPECT_EQ(back.lookup(old_view, towards(old_view), false),
            ilf->lookup(old_view, towards(old_view), false));
}

TEST(AtlasGloss, BadGlossSectionsAreRejectedNamingThem) {
  const auto load_error = [&](const auto& mutate) {
    Ilf ilf = glossy_room().built.ilf;
    auto a = std::make_shared<SurfaceAtlas>(ilf.atlas->with_radiance(ilf.atlas->radiance));
    mutate(*a);
    ilf.atlas = a;
    return saved_and_loaded(ilf, "bad-gloss.tilf");
  };
  EXPECT_EQ(load_error([](SurfaceAtlas&) {}), "loaded");
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.gloss.pop_back(); }).find("gloss"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.gloss[3] = NAN; }).find("gloss"), std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.gloss[3] = 1e9f; }).find("gloss"),
            std::string::npos);
  EXPECT_NE(
      load_error([](SurfaceAtlas& a) { a.glossy[0].roughness = 0.0f; }).find("glossy surface 0"),
      std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) {
              a.glossy[0].kind = static_cast<GlossyLobe::Kind>(9);
            }).find("glossy surface 0"),
            std::string::npos);
  EXPECT_NE(load_error([](SurfaceAtlas& a) { a.glossy[0].surface = -2; }).find("glossy surface 0"),
            std::string::npos);
}

}  // namespace
}  // namespace tilf::ilf
