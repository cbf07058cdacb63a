// DCP against new captures (DESIGN.md §6) on simple-room at low resolution: an intensity
// change must land within 1.2× the noise floor; a move within the thesis-style target (0.015)
// and a measured bound (the full figures: bench_dcp_accuracy).
#include <gtest/gtest.h>
#include <filesystem>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/snapshot.hpp>
#include <tilf/ilf/static_ilf.hpp>
#include <tilf/ilf/surface_atlas.hpp>

#include <memory>

#include "probe_fixture.hpp"

namespace tilf {
namespace {

constexpr std::array<int, 3> kGrid = {3, 1, 3};
// Noisy probes, as the full-size capture's; and coarse ones with little noise, whose floor
// is low enough for DCP's own error to show.
constexpr capture::ProbeSettings kNoisy{64, 32, 128, 0};
constexpr capture::ProbeSettings kQuiet{32, 16, 1024, 0};
constexpr capture::ProbeSettings kHalfNoisy{64, 32, 64, 0};

// fitted: the lamps as SLF fits them to the probes (a real capture's models), on grid.
std::shared_ptr<const ilf::Ilf> capture(const Scene& room, const LightState& state,
                                        std::uint64_t seed,
                                        capture::ProbeSettings settings = kNoisy,
                                        bool fitted = false,
                                        const std::array<int, 3>& grid = kGrid) {
  Scene lit = room;
  apply_light_state(lit, state);
  const EmbreeDevice device;
  const RenderScene render(device, lit);
  const BlackIncidentLight black;
  const PathTracer tracer(render, black);
  settings.seed = seed;
  const std::vector<LightProbe> probes =
      capture::render_probes(tracer, capture::probe_grid(room.capture_region, grid), settings);
  ilf::BuildOptions o;
  o.representation = ilf::Representation::Table;  // DCP on the table, judged entry by entry
  o.face_res = 16;
  o.dir_res = 16;
  if (fitted)
    return std::make_shared<const ilf::Ilf>(
        ilf::build_static_ilf(probes, room, o, ilf::SlfOptions{}).ilf);
  // The scene's own lights, where this state puts them, as the models: nine probes cannot
  // triangulate the 10 cm spot (SLF is judged in slf_accuracy_test.cpp); this judges DCP alone.
  return std::make_shared<const ilf::Ilf>(ilf::build_ilf(probes, room, lit.lights, o));
}

LightState spot(std::optional<Vec3> position, std::optional<float> intensity) {
  LightChange c;
  c.id = "spot";
  c.position = position;
  c.intensity = intensity;
  return LightState{{c}};
}

struct Outcome {
  ilf::ErrorMetrics dcp, floor;
  std::shared_ptr<const ilf::Ilf> truth;  // the new capture DCP is judged against
};

Outcome judge(const Scene& room, ilf::Dcp& dcp, const LightState& change,
              const capture::ProbeSettings& settings = kNoisy, bool fitted = false,
              const std::array<int, 3>& grid = kGrid) {
  dcp.apply(change);
  const auto truth = capture(room, change, 2, settings, fitted, grid);
  const auto second = capture(room, change, 3, settings, fitted, grid);
  const Outcome o{ilf::compare(dcp.snapshot().materialize(), *truth, true),
                  ilf::compare(*second, *truth, true), truth};
  std::printf(
      "dcp nrmse %.4f mape %.2f%% rmse/max %.5f | floor nrmse %.4f mape %.2f%% rmse/max %.5f\n",
      o.dcp.nrmse_luma, o.dcp.mape, o.dcp.rmse_max, o.floor.nrmse_luma, o.floor.mape,
      o.floor.rmse_max);
  return o;
}

TEST(DcpAccuracy, IntensityWithinTheNoiseFloorAndMoveWithinItsMeasuredBound) {
  const Scene room =
      load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/simple-room/scene.json");
  const auto s0 = capture(room, current_light_state(room), 1);
  ilf::DcpOptions options;
  options.upoints = 2048;
  ilf::Dcp dcp(s0, room, current_light_state(room), options);
  ASSERT_FALSE(dcp.lights().empty());

  const Outcome dim = judge(room, dcp, spot({}, 0.4f));
  EXPECT_LE(dim.dcp.nrmse_luma, 1.2f * dim.floor.nrmse_luma);
  EXPECT_LE(dim.dcp.rmse_max, 1.2f * dim.floor.rmse_max);

  const Vec3 start = dcp.lights().front().position;
  dcp.apply(spot(start, 1.0f));
  const Outcome move = judge(room, dcp, spot(start + Vec3(2, 0, 0), {}));
  // Measured: NRMSE 0.155, RMSE/max 0.0046, below the floor of 0.177 / 0.0052 (the capture's
  // fills around the lamp left out of the judging, every bounce read through the views).
  // Before: 0.175 / 0.0052 at the floor; before the spot's edge was averaged over its disk
  // 0.185 / 0.0055; before the model was read through the capture's views 1.30 / 0.038.
  EXPECT_LE(move.dcp.rmse_max, 0.015f);  // the target
  EXPECT_LE(move.dcp.rmse_max, move.floor.rmse_max);
  EXPECT_LE(move.dcp.nrmse_luma, move.floor.nrmse_luma);
  // Still far better than not propagating at all.
  EXPECT_LT(move.dcp.rmse_max, 0.5f * ilf::compare(*s0, *move.truth, true).rmse_max);
}

// With little noise (floor NRMSE 0.07 instead of 0.18) a move's own error shows. Measured:
// NRMSE 0.0696, RMSE/max 0.0022 against a floor of 0.0689 / 0.0022 (history: docs/dcp.md).
TEST(DcpAccuracy, MoveWithinItsBoundWhenTheNoiseIsLow) {
  const Scene room =
      load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/simple-room/scene.json");
  const auto s0 = capture(room, current_light_state(room), 1, kQuiet);
  ilf::Dcp dcp(s0, room, current_light_state(room));
  ASSERT_FALSE(dcp.lights().empty());
  const Vec3 start = dcp.lights().front().position;
  const Outcome move = judge(room, dcp, spot(start + Vec3(2, 0, 0), {}), kQuiet);
  EXPECT_LE(move.dcp.nrmse_luma, 1.1f * move.floor.nrmse_luma);
  EXPECT_LE(move.dcp.rmse_max, 1.1f * move.floor.rmse_max);
}

// The lamps as SLF fits them (72 probes, as the main job's capture, at half kNoisy's samples:
// this judges a bias, not the noise) and the spot moved 5 m, 2 m from the green wall: the
// fitted spot's flux error must not pass into the albedo (docs/dcp.md, emission calibration).
// Measured: NRMSE 0.239, RMSE/max 0.0051 against a floor of 0.257 / 0.0055 (at 128
// spp 0.182 / 0.0039 against 0.183 / 0.0039); the emission calibrated to within 2 % of the
// scene's.
TEST(DcpAccuracy, MoveNearAWallWithFittedLamps) {
  const Scene room =
      load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/simple-room/scene.json");
  constexpr std::array<int, 3> kFull = {6, 2, 6};
  const auto s0 = capture(room, current_light_state(room), 1, kHalfNoisy, true, kFull);
  ilf::Dcp dcp(s0, room, current_light_state(room));
  ASSERT_EQ(dcp.lights().size(), 1u);
  const float scene_flux = luminance(room.find_light("spot")->scaled_emission());
  EXPECT_NEAR(luminance(dcp.lights().front().scaled_emission()), scene_flux, 0.05f * scene_flux);
  const Vec3 start = dcp.lights().front().position;
  const Outcome move = judge(room, dcp, spot(start + Vec3(5, 0, 0), {}), kHalfNoisy, true, kFull);
  EXPECT_LE(move.dcp.nrmse_luma, 1.1f * move.floor.nrmse_luma);
  EXPECT_LE(move.dcp.rmse_max, 1.1f * move.floor.rmse_max);
}

// The exact lamp model calibrated against a capture made with it: the emission scale, which
// rests on the albedo of the floor outside the pool (lit only by the room's bounces, reached
// through few paths: docs/dcp.md's figures), stays near 1. On a smaller capture,
// Dcp.EmissionIsCalibratedAgainstTheWallsTheLampDoesNotLight checks that a model fitted too
// dim is scaled to what the exact one is.
TEST(DcpAccuracy, TheExactLampModelKeepsItsEmission) {
  const Scene room =
      load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/simple-room/scene.json");
  const auto s0 = capture(room, current_light_state(room), 1, kHalfNoisy, false, {2, 1, 2});
  ilf::DcpOptions o;
  o.upoints = 512;
  const ilf::Dcp dcp(s0, room, current_light_state(room), o);
  const float k = dcp.precompute_report().emission_scale.at(0);
  std::printf("emission scale of the exact model: %.3f\n", k);
  // Over capture seeds 1-8: 1.01-1.10.
  EXPECT_NEAR(k, 1.0f, 0.15f);
}

// The studio's atlas from 3×1×3 probes, which see much of the floor and the table's sides only
// at grazing angles: there a texel holds the wall blurred over a footprint of decimetres. At the
// captured state DCP's snapshot sharpens such a texel by the model's ratio at its own point
// (Snapshot::entry). Over the texels it changes by more than 10 %, both values against a path
// trace of the radiance leaving the texel's point (two traces: the noise floor).
TEST(DcpAccuracy, SharpenedAtlasTexelsAreNearerAPathTraceThanTheCapture) {
  const test::RoomProbes room("studio", capture::ProbeSettings{64, 32, 128, 1});
  ilf::BuildOptions o;
  o.representation = ilf::Representation::Atlas;
  const auto ilf = std::make_shared<const ilf::Ilf>(
      ilf::build_ilf(room.grid({3, 1, 3}), room.scene, room.scene.lights, o));
  ASSERT_NE(ilf->atlas, nullptr);
  const ilf::Dcp dcp(ilf, room.scene, current_light_state(room.scene));
  const ilf::Snapshot snapshot = dcp.snapshot();
  const ilf::SurfaceAtlas& atlas = *ilf->atlas;
  std::vector<Rgb> traced, traced2, sharpened, captured;
  std::size_t changed = 0;
  test::for_each_texel(
      atlas, [&](const ilf::AtlasChart& chart, std::uint32_t i, std::uint32_t j, std::uint64_t t) {
        if (!ilf->measured_sample(t)) return;
        const Rgb was = ilf->sample(t), now = snapshot.entry(t);
        if (!(std::abs(luminance(now) - luminance(was)) > 0.1f * luminance(was))) return;
        ++changed;
        // ~390 path traces, every tenth texel by place: the same ones whatever else changes.
        if (t % 10 != 0) return;
        const auto ray = test::texel_ray(room.render, chart, i, j);
        if (!ray) return;
        Rng rng(t, 1);
        traced.push_back(test::mean_radiance(room.tracer, *ray, 256, rng));
        traced2.push_back(test::mean_radiance(room.tracer, *ray, 256, rng));
        sharpened.push_back(now);
        captured.push_back(was);
      });
  ASSERT_GT(traced.size(), 100u);
  const ilf::ErrorMetrics s = ilf::compare(sharpened, traced), c = ilf::compare(captured, traced),
                          floor = ilf::compare(traced2, traced);
  std::printf(
      "%zu texels sharpened by more than 10 %%, %zu traced: NRMSE sharpened %.3f, captured "
      "%.3f (two traces %.3f)\n",
      changed, traced.size(), s.nrmse_luma, c.nrmse_luma, floor.nrmse_luma);
  // Measured: 0.098 against the captured value's 0.309 and a floor of 0.087.
  EXPECT_LT(s.nrmse_luma, 0.5f * c.nrmse_luma);
  EXPECT_LT(s.nrmse_luma, 1.25f * floor.nrmse_luma);
}

}  // namespace
}  // namespace tilf
