#include <gtest/gtest.h>
#include <tilf/ilf/hemisphere_map.hpp>
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/rng.hpp>

#include <set>

namespace tilf::ilf {
namespace {

Bounds3 region() {
  Bounds3 b;
  b.lo = Vec3(-5, 0.5f, -5);
  b.hi = Vec3(5, 2, 5);
  return b;
}

TEST(HemisphereMap, RoundTripsAndStaysInTheHemisphere) {
  Rng rng(1, 2);
  for (int i = 0; i < 20000; ++i) {
    const Vec2 s = rng.uniform2();
    const Vec3 d = square_to_hemisphere(s);
    ASSERT_NEAR(glm::length(d), 1.0f, 1e-5f);
    ASSERT_GE(d.z, 0.0f);
    const Vec2 back = hemisphere_to_square(d);
    ASSERT_NEAR(back.x, s.x, 2e-4f) << s.x << "," << s.y;
    ASSERT_NEAR(back.y, s.y, 2e-4f) << s.x << "," << s.y;
  }
}

TEST(HemisphereMap, BinsHaveEqualSolidAngle) {
  // Monte Carlo: uniform hemisphere directions land in each of 4x4 bins with probability 1/16.
  Rng rng(3, 4);
  const int n = 160000;
  int counts[16] = {};
  for (int i = 0; i < n; ++i) {
    const Vec2 u = rng.uniform2();
    const float z = u.x, r = std::sqrt(1.0f - z * z), phi = 2.0f * kPi * u.y;
    const Vec2 s = hemisphere_to_square(Vec3(r * std::cos(phi), r * std::sin(phi), z));
    ++counts[std::min(3, int(s.y * 4)) * 4 + std::min(3, int(s.x * 4))];
  }
  for (const int c : counts)
    EXPECT_NEAR(c, n / 16, 5 * std::sqrt(n / 16.0));
}

TEST(Layout, CellsFollowTheRegionsAspectAndIndicesAreDense) {
  const Layout l = Layout::make(region(), 20, 4);
  EXPECT_EQ(l.cells[2], glm::ivec2(20, 20));  // -y: z by x, 10 x 10 m
  EXPECT_EQ(l.cells[0], glm::ivec2(20, 3));   // -x: 10 m of z by 1.5 m of y (3 cells)
  std::set<std::size_t> seen;
  for (int f = 0; f < kFaceCount; ++f) {
    for (int j = 0; j < l.cells[f].y; ++j) {
      for (int i = 0; i < l.cells[f].x; ++i) {
        for (int b = 0; b < l.dir_res; ++b) {
          for (int a = 0; a < l.dir_res; ++a)
            seen.insert(l.index(f, i, j, a, b));
        }
      }
    }
  }
  EXPECT_EQ(seen.size(), l.entry_count);
  EXPECT_EQ(*seen.rbegin(), l.entry_count - 1);
  EXPECT_THROW(Layout::make(Bounds3{}, 8, 8), std::invalid_argument);
  EXPECT_THROW(Layout::make(region(), 0, 8), std::invalid_argument);
}

TEST(Layout, FacesPointOutwardAndAreRightHanded) {
  const Layout l = Layout::make(region(), 8, 4);
  for (int f = 0; f < kFaceCount; ++f) {
    const FaceFrame fr = l.frame(f);
    const Vec3 centre = 0.5f * (region().lo + region().hi);
    EXPECT_GT(glm::dot(fr.normal, l.cell_center(f, 0, 0) - centre), 0.0f) << face_name(f);
    EXPECT_NEAR(glm::dot(glm::cross(fr.u, fr.v), fr.normal), 1.0f, 1e-6f) << face_name(f);
    EXPECT_EQ(face_from_name(face_name(f)), f);
  }
}

TEST(Layout, LocateFindsTheEntryALineLeavesThrough) {
  const Layout l = Layout::make(region(), 16, 8);
  for (int f = 0; f < kFaceCount; ++f) {
    for (const auto& [i, j, a, b] :
         {std::array{0, 0, 0, 0}, std::array{1, 2, 3, 4}, std::array{0, 0, 7, 7}}) {
      if (i >= l.cells[f].x || j >= l.cells[f].y) continue;
      const Vec3 x = l.cell_center(f, i, j);
      const Vec3 d = l.bin_direction(f, a, b);
      // From a point inside the region on the entry's line, the line leaves through the entry.
      const TableCoord c = l.locate(x - 0.01f * d, d);
      EXPECT_EQ(c.face, f);
      EXPECT_NEAR(c.fu, i + 0.5f, 1e-2f);
      EXPECT_NEAR(c.fv, j + 0.5f, 1e-2f);
      EXPECT_NEAR(c.fa, a + 0.5f, 1e-3f);
      EXPECT_NEAR(c.fb, b + 0.5f, 1e-3f);
    }
  }
}

Ilf constant_ilf(const Rgb& value) {
  Ilf ilf;
  ilf.layout = Layout::make(region(), 8, 4);
  ilf.table.assign(ilf.layout.entry_count, value);
  ilf.hits.assign(ilf.layout.entry_count, HitRecord{1.0f, 0, -1, HitKind::Wall, 0});
  return ilf;
}

TEST(IlfLookup, ConstantTableGivesTheConstantEverywhere) {
  const Ilf ilf = constant_ilf(Rgb(0.25f, 0.5f, 1.0f));
  Rng rng(5, 6);
  for (int i = 0; i < 2000; ++i) {
    const Vec3 o =
        region().lo + Vec3(rng.uniform(), rng.uniform(), rng.uniform()) * region().extent();
    const Vec2 u = rng.uniform2();
    const float z = 1 - 2 * u.x, r = std::sqrt(1 - z * z);
    const Vec3 d(r * std::cos(2 * kPi * u.y), z, r * std::sin(2 * kPi * u.y));
    const Rgb v = ilf.lookup(o, d);
    ASSERT_NEAR(v.g, 0.5f, 1e-5f);
  }
  // Outside the region, non-finite input: still defined.
  EXPECT_NEAR(ilf.lookup(Vec3(100, 100, 100), Vec3(0, 1, 0)).b, 1.0f, 1e-5f);
  EXPECT_EQ(ilf.lookup(Vec3(NAN), Vec3(0, 1, 0)), Rgb(0.0f));
}

TEST(IlfLookup, LightEntriesAreLeftOutWhenAsked) {
  Ilf ilf = constant_ilf(Rgb(1.0f));
  for (std::size_t e = 0; e < ilf.layout.entry_count; ++e) {
    if (e % 2 == 0) {
      ilf.table[e] = Rgb(1000.0f);
      ilf.hits[e].kind = HitKind::Light;
      ilf.hits[e].light = 0;
    }
  }
  const Vec3 o(0.3f, 1.1f, -0.2f), d = glm::normalize(Vec3(0.2f, 1.0f, 0.1f));
  EXPECT_GT(ilf.lookup(o, d, true).r, 100.0f);
  EXPECT_NEAR(ilf.lookup(o, d, false).r, 1.0f, 1e-5f);
}

}  // namespace
}  // namespace tilf::ilf
