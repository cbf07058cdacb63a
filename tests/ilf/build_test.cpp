// ilf::build around the lamps: the probe pixels a light covers are filled in, the entries'
// views avoid them where another probe sees the same wall point, and the entries no probe
// sees past a lamp are flagged (kHitFilled).
#include <gtest/gtest.h>

#include <tilf/ilf/static_ilf.hpp>

#include "probe_fixture.hpp"

namespace tilf::ilf {
namespace {

struct Filled {
  std::size_t walls = 0, filled = 0, flagged = 0;
};

// Checks that no wall entry holds lamp light (the lamps are 10^3-10^4 times brighter than
// the brightest wall seen 0.5 rad away from every lamp) and that the flagged walls lie around
// the lamps: within `near` m of one, on the line from some probe past it.
Filled check_around_the_lamps(const Ilf& ilf, std::span<const LightProbe> probes,
                              std::span<const Light> lamps, float near) {
  float wall_max = 0.0f;
  for (const LightProbe& p : probes) {
    for (int y = 0; y < p.image.height; ++y) {
      for (int x = 0; x < p.image.width; ++x) {
        bool away = true;
        for (const Light& l : lamps) {
          const Vec3 to_lamp = glm::normalize(l.position - p.position);
          away = away && glm::dot(p.pixel_direction(x, y), to_lamp) < std::cos(0.5f);
        }
        if (away) wall_max = std::max(wall_max, luminance(p.image.at(x, y)));
      }
    }
  }
  EXPECT_GT(wall_max, 0.0f);
  Filled out;
  float measured_max = 0.0f;
  const Layout& layout = ilf.layout;
  for (std::size_t e = 0; e < ilf.table.size(); ++e) {
    const HitRecord& h = ilf.hits[e];
    if ((h.flags & kHitFilled) != 0) ++out.flagged;  // walls, and lines that meet a lamp
    if (h.kind != HitKind::Wall) continue;
    ++out.walls;
    EXPECT_LT(luminance(ilf.table[e]), 1.5f * wall_max) << e;
    if (h.measured_wall()) {
      measured_max = std::max(measured_max, luminance(ilf.table[e]));
      continue;
    }
    ++out.filled;
    const auto [face, i, j] = layout.cell(e / layout.entries_per_cell());
    const std::size_t bin = e - layout.index(face, i, j, 0, 0);
    const Vec3 dir = layout.bin_direction(face, static_cast<int>(bin % layout.dir_res),
                                          static_cast<int>(bin / layout.dir_res));
    const Vec3 y = layout.cell_center(face, i, j) + h.distance * dir;
    float nearest = INFINITY;
    for (const Light& l : lamps)
      nearest = std::min(nearest, glm::length(y - l.position));
    EXPECT_LT(nearest, near) << e;
  }
  EXPECT_GT(measured_max, 0.5f * wall_max);  // the brightest walls are measured
  std::printf("%zu of %zu wall entries filled in\n", out.filled, out.walls);
  return out;
}

// A coarse table: these tests are about which entries are measured, not about resolution.
BuildOptions coarse() {
  BuildOptions options;
  options.representation = Representation::Table;
  options.face_res = 16;
  options.dir_res = 16;
  return options;
}

TEST(IlfBuild, LampPixelsAreFilledInAndOnlyWallsSeenPastALampEverywhereAreFlagged) {
  const test::RoomProbes room("simple-room", {32, 16, 16, 1});
  const std::vector<LightProbe> probes = room.grid({3, 1, 3});
  const BuildOptions options = coarse();
  const Ilf ilf = build_ilf(probes, room.scene, room.scene.lights, options);
  // The spot hangs 0.5 m below the ceiling: the ceiling around it is seen past it.
  const Filled f = check_around_the_lamps(ilf, probes, room.scene.lights, 2.5f);
  // Few: a view that would blend a filled pixel gives way to another probe's.
  EXPECT_GT(f.filled, 0u);
  EXPECT_LT(f.filled, f.walls / 100);
  EXPECT_EQ(ilf.provenance["entries"]["filled"].get<std::size_t>(), f.flagged);
  EXPECT_EQ(ilf.capture.light_margin_pixels, options.light_margin_pixels);
  EXPECT_EQ(ilf.capture.views_per_entry, options.probes_per_entry);
  ASSERT_EQ(ilf.capture.probes.size(), probes.size());
  EXPECT_EQ(ilf.capture.probes[1].position, probes[1].position);
}

// The same with the lamps SLF fits to the probes (panels and a spot), as for a real capture.
TEST(IlfBuild, FittedLampsLeaveNoLampLightInTheTable) {
  const test::RoomProbes room("studio", {64, 32, 32, 1});
  const std::vector<LightProbe> probes = room.grid({3, 1, 3});
  Progress progress;
  BuildOptions options = coarse();
  options.progress = &progress;
  const StaticIlf s = build_static_ilf(probes, room.scene, options, SlfOptions{});
  // Every cell traced is counted, once (what `tilf ilf build` shows).
  EXPECT_EQ(progress.total(), s.ilf.layout.cell_count());
  EXPECT_EQ(progress.done(), progress.total());
  ASSERT_EQ(s.ilf.lights.size(), room.scene.lights.size());
  const Filled f = check_around_the_lamps(s.ilf, probes, s.ilf.lights, 2.5f);
  // Measured 2.2 %: the ceiling right around the flush panels, which every probe sees past
  // their edges (5.8 % when a rect's footprint was its bounding disk).
  EXPECT_LT(f.filled, f.walls * 3 / 100);
}

}  // namespace
}  // namespace tilf::ilf

namespace tilf::ilf {
namespace {

// Pixels a probe's mask marks unmeasured (LightProbe::valid: a mirror ball's blind spot, the
// photographer) never reach the table: each probe here has a band of garbage a thousand times
// brighter than any wall, masked, and the other probes see those walls.
TEST(IlfBuild, MaskedProbePixelsAreNotMeasurements) {
  const test::RoomProbes room("simple-room", {32, 16, 16, 1});
  const std::vector<LightProbe> clean = room.grid({3, 1, 3});
  std::vector<LightProbe> masked = clean;
  for (std::size_t k = 0; k < masked.size(); ++k) {
    LightProbe& p = masked[k];
    p.valid.assign(p.image.size(), 1);
    for (int y = 0; y < p.image.height; ++y)
      for (int x = 0; x < 4; ++x) {
        const int col = (static_cast<int>(k) * 3 + x) % p.image.width;
        p.image.at(col, y) = Rgb(1e4f);
        p.valid[static_cast<std::size_t>(y) * p.image.width + col] = 0;
      }
  }
  const Ilf ilf = build_ilf(masked, room.scene, room.scene.lights, coarse());
  check_around_the_lamps(ilf, clean, room.scene.lights, 2.5f);  // walls below 1.5 x the brightest
}

}  // namespace
}  // namespace tilf::ilf
