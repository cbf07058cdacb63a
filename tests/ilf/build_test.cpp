// ilf::build around the lamps: the probe pixels a light covers are filled in, the entries'
// views avoid them where another probe sees the same wall point, and the entries no probe
// sees past a lamp are flagged (kHitFilled).
#include <gtest/gtest.h>

#include "probe_fixture.hpp"

namespace tilf::ilf {
namespace {

TEST(IlfBuild, LampPixelsAreFilledInAndOnlyWallsSeenPastALampEverywhereAreFlagged) {
  const test::RoomProbes room("simple-room", {32, 16, 16, 1});
  const std::vector<LightProbe> probes = room.grid({3, 1, 3});
  BuildOptions options;
  options.face_res = 16;
  options.dir_res = 16;
  const Ilf ilf = build_ilf(probes, room.scene, room.scene.lights, options);
  const Light& spot = room.scene.lights.at(0);

  // The brightest wall the probes see away from the lamp (the spot's pool on the floor).
  float wall_max = 0.0f;
  for (const LightProbe& p : probes) {
    for (int y = 0; y < p.image.height; ++y) {
      for (int x = 0; x < p.image.width; ++x) {
        const Vec3 to_lamp = glm::normalize(spot.position - p.position);
        if (glm::dot(p.pixel_direction(x, y), to_lamp) > std::cos(0.5f)) continue;
        wall_max = std::max(wall_max, luminance(p.image.at(x, y)));
      }
    }
  }
  ASSERT_GT(wall_max, 0.0f);
  std::size_t walls = 0, filled = 0, flagged = 0;
  float measured_max = 0.0f;
  const Layout& layout = ilf.layout;
  for (std::size_t e = 0; e < ilf.table.size(); ++e) {
    const HitRecord& h = ilf.hits[e];
    if ((h.flags & kHitFilled) != 0) ++flagged;  // walls, and lines that meet the lamp
    if (h.kind != HitKind::Wall) continue;
    ++walls;
    // No lamp light in any wall entry, filled in or measured (the lamp is 10^4 times brighter).
    EXPECT_LT(luminance(ilf.table[e]), 1.5f * wall_max) << e;
    if (h.measured_wall()) {
      measured_max = std::max(measured_max, luminance(ilf.table[e]));
      continue;
    }
    ++filled;
    // Flagged walls lie behind the spot as the probes see it: the ceiling around it.
    const auto [face, i, j] = layout.cell(e / layout.entries_per_cell());
    const std::size_t bin = e - layout.index(face, i, j, 0, 0);
    const Vec3 dir = layout.bin_direction(face, static_cast<int>(bin % layout.dir_res),
                                          static_cast<int>(bin / layout.dir_res));
    const Vec3 y = layout.cell_center(face, i, j) + h.distance * dir;
    EXPECT_EQ(room.scene.surfaces.at(h.surface).name, "ceiling") << e;
    EXPECT_LT(std::hypot(y.x - spot.position.x, y.z - spot.position.z), 2.5f) << e;
  }
  EXPECT_GT(measured_max, 0.5f * wall_max);  // the pool is measured
  // Few: a view that would blend a filled pixel gives way to another probe's.
  EXPECT_GT(filled, 0u);
  EXPECT_LT(filled, walls / 100);
  EXPECT_EQ(ilf.provenance["entries"]["filled"].get<std::size_t>(), flagged);
  std::printf("%zu of %zu wall entries filled in\n", filled, walls);
  EXPECT_EQ(ilf.provenance["light_margin_pixels"].get<float>(), options.light_margin_pixels);
}

}  // namespace
}  // namespace tilf::ilf
