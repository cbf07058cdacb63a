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

TEST(IlfAccuracy, HeldOutProbesMatchAndErrorFallsWithDensity) {
  const RoomProbes& room = simple_room();
  // Fractions of the capture region, away from the grid's cell centres.
  std::vector<Vec3> held_out;
  const Bounds3 r = room.scene.capture_region;
  for (const Vec3& f : {Vec3(0.37f, 0.3f, 0.61f), Vec3(0.82f, 0.55f, 0.2f), Vec3(0.15f, 0.7f, 0.9f),
                        Vec3(0.55f, 0.45f, 0.42f)}) {
    held_out.push_back(r.lo + f * r.extent());
  }
  std::vector<LightProbe> truth, truth2;
  for (std::size_t i = 0; i < held_out.size(); ++i) {
    truth.push_back(room.probe(held_out[i], 1000 + i));
    truth2.push_back(room.probe(held_out[i], 1000 + i, 77));  // same place, other seed
  }
  float error[2] = {0, 0}, floor = 0;
  const std::array<std::array<int, 3>, 2> densities{{{2, 1, 2}, {5, 2, 5}}};
  for (int d = 0; d < 2; ++d) {
    const auto probes = room.grid(densities[d]);
    const Ilf ilf = build_ilf(probes, room.scene, room.scene.lights, BuildOptions{});
    for (std::size_t i = 0; i < held_out.size(); ++i) {
      const Image& gt = truth[i].image;
      const auto keep = test::indirect_mask(room.scene, held_out[i], gt.width, gt.height);
      const Image slice = slice_at(ilf, held_out[i], gt.width, gt.height, false);
      error[d] += test::compare_masked(slice, gt, keep).nrmse_luma / held_out.size();
      if (d == 0)
        floor += test::compare_masked(truth2[i].image, gt, keep).nrmse_luma / held_out.size();
    }
  }
  std::printf("held-out NRMSE: 2x1x2 probes %.4f, 5x2x5 probes %.4f; noise floor %.4f\n", error[0],
              error[1], floor);
  // Measured with the atlas: 0.108 (4 probes), 0.095 (50 probes), noise floor 0.116 (the 32/32
  // table: 0.138, 0.093). The prediction blends several probes, so it is less noisy than the
  // single render it is compared with.
  EXPECT_LT(error[1], 0.9f * error[0]);
  EXPECT_LT(error[1], 0.12f);
  EXPECT_LT(error[1], 1.2f * floor);
}

}  // namespace
}  // namespace tilf::ilf
