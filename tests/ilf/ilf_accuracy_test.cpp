// Accuracy of the static ILF against path-traced probes (DESIGN.md §4, §6), beside the noise
// floor of two renders of the same probe with different seeds. Label "accuracy": Release only.
#include <gtest/gtest.h>
#include <tilf/ilf/slice.hpp>

#include "probe_fixture.hpp"

namespace tilf::ilf {
namespace {

using test::RoomProbes;

const RoomProbes& simple_room() {
  static const RoomProbes room("studio", capture::ProbeSettings{64, 32, 128, 1});
  return room;
}

TEST(IlfAccuracy, SliceAtAProbeReproducesIt) {
  const RoomProbes& room = simple_room();
  const auto probes = room.grid({4, 2, 4});
  const Ilf ilf = build_ilf(probes, room.scene, room.scene.lights, BuildOptions{});
  for (const int k : {0, 5, 13, 31}) {
    const LightProbe& p = probes[k];
    const Image slice = slice_at(ilf, p.position, p.image.width, p.image.height, false);
    const auto keep = test::indirect_mask(room.scene, p.position, p.image.width, p.image.height);
    const ErrorMetrics m = test::compare_masked(slice, p.image, keep);
    std::printf("probe %d at its own position: NRMSE %.4f MAPE %.2f%% RMSE/max %.4f\n", k,
                m.nrmse_luma, m.mape, m.rmse_max);
    // Measured 0.077-0.101 NRMSE, 6.2-8.0 % MAPE (studio, 64x32 probes at 128 spp; the 32/32
    // table: 0.072-0.085, 6.1-7.1 %): the atlas reads each wall point from the probes with the
    // finest footprint there, often a neighbour nearer the wall, whose noise is not this one's.
    EXPECT_LT(m.nrmse_luma, 0.115f) << k;
    EXPECT_LT(m.mape, 9.0f) << k;
  }
}

// Held-out slices (the light at points between the probes) of the default representation, the
// surface atlas, against probes path-traced there, per room: relative L1 on luminance at 32×16
// (slices at 128×64 and truths at 64×32 box-filtered down), the lamps' own directions left
// out, beside the noise floor of a second truth.
struct HeldOut {
  const char* room;
  float bound;        // relative L1, measured when written (printed), with a margin
  float floor_ratio;  // the most the error may be over the noise floor
};

class IlfHeldOut : public testing::TestWithParam<HeldOut> {};

TEST_P(IlfHeldOut, SlicesBetweenProbesMatchAPathTraceThere) {
  const HeldOut& param = GetParam();
  const RoomProbes room(param.room, capture::ProbeSettings{64, 32, 64, 1});
  const RoomProbes truth(param.room, capture::ProbeSettings{64, 32, 512, 7});
  const auto probes = room.grid({6, 2, 6});
  const Ilf ilf = build_ilf(probes, room.scene, room.scene.lights, BuildOptions{});
  ASSERT_NE(ilf.atlas, nullptr);
  const Bounds3 r = room.scene.capture_region;
  float error = 0.0f, floor = 0.0f, plain = 0.0f;
  // The same probes fused as if every surface were Lambertian (only glossy rooms differ).
  const bool glossy = !ilf.atlas->glossy.empty();
  BuildOptions lambertian;
  lambertian.atlas.glossy_lobes = false;
  const Ilf no_lobes =
      glossy ? build_ilf(probes, room.scene, room.scene.lights, lambertian) : Ilf{};
  // Between the grid's cell centres ((i + 0.5) / 6 across, (j + 0.5) / 2 up) on every axis.
  const std::array<Vec3, 3> fractions{Vec3(0.333f, 0.45f, 0.667f), Vec3(0.833f, 0.55f, 0.167f),
                                      Vec3(0.167f, 0.5f, 0.5f)};
  const Vec3 cell = r.extent() / Vec3(6, 2, 6);
  for (std::size_t i = 0; i < fractions.size(); ++i) {
    const Vec3 at = r.lo + fractions[i] * r.extent();
    float nearest = INFINITY;
    for (const LightProbe& p : probes)
      nearest = std::min(nearest, glm::length(p.position - at));
    ASSERT_GT(nearest, 0.4f * std::min({cell.x, cell.y, cell.z}))
        << "point " << i << " is a probe's";
    const Image gt = box_downsample(truth.probe(at, 1000 + i).image, 32, 16);
    const Image gt2 = box_downsample(truth.probe(at, 1000 + i, 77).image, 32, 16);
    const Image slice = box_downsample(slice_at(ilf, at, 128, 64, true), 32, 16);
    const auto keep = test::indirect_mask(room.scene, at, 32, 16);
    error += test::relative_l1(slice, gt, keep) / fractions.size();
    floor += test::relative_l1(gt2, gt, keep) / fractions.size();
    if (glossy) {
      const Image flat = box_downsample(slice_at(no_lobes, at, 128, 64, true), 32, 16);
      plain += test::relative_l1(flat, gt, keep) / fractions.size();
    }
  }
  std::printf(
      "%s held out, atlas of 6x2x6 64x32 probes at 64 spp: relative L1 %.4f, noise floor "
      "%.4f (512 spp)\n",
      param.room, error, floor);
  EXPECT_LT(error, param.bound);
  // The truth's own noise dominates at 512 spp: the atlas stays near it (the 32/32 table, whose
  // blur is its own error, would be 1.5-2x above it).
  EXPECT_LT(error, param.floor_ratio * floor);
  if (glossy) {
    std::printf("%s held out without the glossy lobes: relative L1 %.4f\n", param.room, plain);
    EXPECT_LT(error, plain);
  }
}

// Measured 0.096 (simple-room), 0.097 (uneven-room), 0.021 (studio), 0.116 (glossy-room; 0.219
// fused as if Lambertian), against noise floors of 0.093, 0.095, 0.020, 0.104 at 512 spp. With
// 2048-spp truths (bench_ilf_accuracy, 10 points, 256-spp probes): atlas 0.065, 0.066, 0.015, the
// 32/32 table 0.137, 0.138, 0.021, floors 0.045, 0.046, 0.011.
INSTANTIATE_TEST_SUITE_P(Rooms, IlfHeldOut,
                         testing::Values(HeldOut{"simple-room", 0.12f, 1.25f},
                                         HeldOut{"uneven-room", 0.12f, 1.25f},
                                         HeldOut{"studio", 0.027f, 1.25f},
                                         HeldOut{"glossy-room", 0.14f, 1.25f}),
                         [](const testing::TestParamInfo<HeldOut>& room_info) {
                           std::string name = room_info.param.room;
                           std::erase(name, '-');
                           return name;
                         });

}  // namespace
}  // namespace tilf::ilf
