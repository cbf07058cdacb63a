// DCP: closed forms, form factors, UPoints, and the change/skip/stability behaviour on a small
// captured simple-room.
#include <gtest/gtest.h>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/capture_views.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/half.hpp>
#include <tilf/ilf/metrics.hpp>
#include <tilf/render/onb.hpp>
#include <tilf/render/sampling.hpp>
#include <tilf/render/scene_loader.hpp>

#include <cstdio>
#include <functional>
#include <memory>
#include <nlohmann/json.hpp>

#include "../render/test_scenes.hpp"
#include "probe_fixture.hpp"

namespace tilf {
namespace {

bool all_finite_nonnegative(std::span<const Rgb> v) {
  for (const Rgb& c : v)
    if (!is_finite(c) || c.r < 0.0f || c.g < 0.0f || c.b < 0.0f) return false;
  return true;
}

float max_relative_difference(std::span<const Rgb> a, std::span<const Rgb> b) {
  float scale = 0.0f, diff = 0.0f;
  for (std::size_t k = 0; k < a.size(); ++k) {
    scale = std::max(scale, max_component(glm::abs(b[k])));
    diff = std::max(diff, max_component(glm::abs(a[k] - b[k])));
  }
  return scale > 0.0f ? diff / scale : diff;
}

TEST(DcpClosedForm, PointLightIsInverseSquareCosine) {
  const Light l = test::point_light("p", Vec3(0, 2, 0), 10.0f, 0.01f);
  const Vec3 x(1.5f, 0, 0);
  const Vec3 to = l.position - x;
  const float d2 = glm::dot(to, to);
  const float expected = (to.y / std::sqrt(d2)) / (d2 + 1e-4f);
  EXPECT_NEAR(ilf::irradiance_factor(l, x, Vec3(0, 1, 0)), expected, 1e-6f);
  EXPECT_EQ(ilf::irradiance_factor(l, x, Vec3(0, -1, 0)), 0.0f);  // facing away
}

TEST(DcpClosedForm, SpotIsZeroOutsideItsCone) {
  Light l = test::point_light("s", Vec3(0, 3, 0), 10.0f, 0.01f);
  l.type = LightType::Spot;
  l.direction = Vec3(0, -1, 0);
  l.cone_angle = glm::radians(30.0f);
  l.falloff = 0.0f;
  EXPECT_NEAR(ilf::irradiance_factor(l, Vec3(0, 0, 0), Vec3(0, 1, 0)), 1.0f / (9.0f + 1e-4f),
              1e-6f);
  EXPECT_EQ(ilf::irradiance_factor(l, Vec3(2, 0, 0), Vec3(0, 1, 0)), 0.0f);  // 33.7° off axis
}

// Near the cone's edge each point of the disk sends its own cone (as the renderer's disk
// does): the pool's edge is the disk-averaged profile, wider than the centre's cone.
TEST(DcpClosedForm, SpotEdgeIsTheProfileAveragedOverTheDisk) {
  Light l = test::point_light("s", Vec3(0, 3, 0), 10.0f, 0.3f);
  l.type = LightType::Spot;
  l.direction = Vec3(0, -1, 0);
  l.cone_angle = glm::radians(30.0f);
  l.falloff = 0.2f;  // the profile falls from 12° to 15°: 0.64 to 0.80 m from the axis
  const Vec3 up(0, 1, 0);
  const Onb frame = Onb::from_normal(l.direction);
  const auto disk_integral = [&](const Vec3& x) {
    Rng rng(3, 1);
    double sum = 0.0;
    const int n = 200000;
    for (int i = 0; i < n; ++i) {
      const Vec2 d = sample_uniform_disk(rng.uniform2()) * l.radius;
      const Vec3 q = l.position + frame.to_world(Vec3(d.x, d.y, 0.0f));
      const Vec3 w = q - x;
      const float r2 = glm::dot(w, w);
      const Vec3 wi = w / std::sqrt(r2);
      const float cos_l = -glm::dot(wi, l.direction), cos_x = glm::dot(up, wi);
      if (cos_l > 0.0f && cos_x > 0.0f) sum += spot_profile(l, cos_l) * cos_l * cos_x / r2;
    }
    return static_cast<float>(sum / n);
  };
  // A disk that looks large (5.7°) and one that looks small (1°) against the 3° edge.
  for (const float radius : {0.3f, 0.05f}) {
    l.radius = radius;
    const float peak = ilf::irradiance_factor(l, Vec3(0), up);
    EXPECT_NEAR(peak, disk_integral(Vec3(0)), 0.01f * peak);
    for (float r = 0.5f; r < 1.25f; r += 0.05f) {
      const Vec3 x(r, 0, 0);
      EXPECT_NEAR(ilf::irradiance_factor(l, x, up), disk_integral(x), 0.02f * peak)
          << "radius " << radius << ", " << r << " m from the axis";
    }
  }
  // Beyond the centre's cone the disk's edge still lights the floor.
  l.radius = 0.3f;
  const float peak = ilf::irradiance_factor(l, Vec3(0), up);
  const Vec3 outside(0.9f, 0, 0);
  EXPECT_EQ(spot_profile(l, -glm::dot(glm::normalize(l.position - outside), l.direction)), 0.0f);
  EXPECT_GT(ilf::irradiance_factor(l, outside, up), 0.05f * peak);
  EXPECT_EQ(ilf::irradiance_factor(l, Vec3(1.5f, 0, 0), up), 0.0f);  // beyond every point's
}

// Lambert's polygon formula against a Monte Carlo integral over the rectangle, including a
// receiver that sees the rectangle partly below its horizon.
TEST(DcpClosedForm, RectMatchesIntegralIncludingHorizonClipping) {
  const Light l = test::rect_light("r", Vec3(0, 2, 0), Vec3(0, -1, 0), 1.0f, 1.0f);
  struct Case {
    Vec3 x, n;
  };
  for (const Case& c : {Case{Vec3(0.3f, 0, 0.2f), Vec3(0, 1, 0)},
                        Case{Vec3(0.2f, 2.0f - 0.3f, 0.0f), glm::normalize(Vec3(1, 0.2f, 0))}}) {
    Rng rng(7, 1);
    double sum = 0.0;
    const int n = 400000;
    for (int i = 0; i < n; ++i) {
      const Vec2 u = rng.uniform2();
      const Vec3 p =
          l.position + (u.x - 0.5f) * l.tangent + (u.y - 0.5f) * glm::cross(l.direction, l.tangent);
      const Vec3 d = p - c.x;
      const float r2 = glm::dot(d, d);
      const Vec3 w = d / std::sqrt(r2);
      const float cx = glm::dot(c.n, w), cl = -glm::dot(l.direction, w);
      if (cx > 0.0f && cl > 0.0f) sum += cx * cl / r2;
    }
    const float mc = static_cast<float>(sum / n);  // area 1 m²
    EXPECT_NEAR(ilf::irradiance_factor(l, c.x, c.n), mc, 0.01f * mc + 1e-4f);
  }
  // Behind a one-sided panel: nothing.
  EXPECT_EQ(ilf::irradiance_factor(l, Vec3(0, 3, 0), Vec3(0, -1, 0)), 0.0f);
}

TEST(DcpUPoints, EqualPatchesOnTheSurfacesAndDegenerateTrianglesSkipped) {
  Scene room = load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/simple-room/scene.json");
  Surface bad;
  bad.name = "degenerate";
  bad.mesh.positions = {Vec3(0, 1, 0), Vec3(0, 1, 0), Vec3(1, 1, 0), Vec3(NAN, 1, 0)};
  bad.mesh.indices = {glm::uvec3(0, 1, 2), glm::uvec3(0, 2, 3)};
  room.surfaces.push_back(bad);
  const auto up = ilf::sample_upoints(room, 1000, 3);
  ASSERT_EQ(up.size(), 1000u);
  const float area = up.front().area;
  EXPECT_NEAR(area * 1000.0f, 728.0f, 0.5f);  // 14×14×2 + 14×6×4 m²
  for (const ilf::UPoint& u : up) {
    EXPECT_TRUE(is_finite(u.position));
    EXPECT_NE(u.surface, static_cast<int>(room.surfaces.size()) - 1);
    EXPECT_EQ(u.area, area);
    EXPECT_NEAR(glm::length(u.normal), 1.0f, 1e-5f);
  }
  // Per surface the count follows the area: the floor holds 196/728 of the room.
  const auto on_floor = std::count_if(up.begin(), up.end(), [](auto& u) { return u.surface == 0; });
  EXPECT_NEAR(static_cast<double>(on_floor), 1000.0 * 196.0 / 728.0, 2.0);
}

// Found by tests/fuzz (capture_views): an atlas chart 10^21 m away was linked by converting its
// grid cell to int, undefined behaviour (UBSan); far or non-finite points now link to nothing.
TEST(DcpUPoints, PointsFarOutsideTheRoomLinkToNothing) {
  const Scene room =
      load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/simple-room/scene.json");
  const auto up = ilf::sample_upoints(room, 256, 1);
  const std::vector<ilf::UPoint> far = {{Vec3(3.6e21f, 1.0f, -2e30f), Vec3(0, 1, 0), 0.0f, 0},
                                        {Vec3(NAN, 1.0f, 0.0f), Vec3(0, 1, 0), 0.0f, 0},
                                        {Vec3(0.0f, -INFINITY, 0.0f), Vec3(0, 1, 0), 0.0f, 0}};
  for (const ilf::PointLink& l : ilf::link_points(far, up))
    for (const float w : l.weight)
      EXPECT_FALSE(w > 0.0f);
}

// The bounces in a closed room: with uniform albedo ρ and irradiance E every patch sends
// ρE/π / (1 − ρ), exactly and through the clusters; a pool of light spreads the same energy
// both ways, and the clustered patches stay near the exact ones.
// An entry's links in 16 bits: the ids as given, each weight within 2^-17 of its float but the
// largest, which takes the rounding (exactly 65535 in all), a tiny weight's slot still used, a
// link without weight unused.
TEST(DcpUPoints, EntryLinksQuantiseTheWeightsToSumToOne) {
  ilf::EntryLinks links(3);
  EXPECT_FALSE(links.has_links(0));
  EXPECT_EQ(links.surface(0), -1);
  EXPECT_TRUE(std::isinf(links.distance(0)));
  links.set(1, {{7, 65535, 3, 9}, {0.5f, 0.3f, 0.2f - 1e-6f, 1e-6f}});
  links.set(2, {{4, 5, 0, 0}, {0.0f, 1.0f, 0.0f, 0.0f}});
  EXPECT_TRUE(links.has_links(1));
  std::uint32_t sum = 0;
  for (int s = 0; s < ilf::kLinks; ++s)
    sum += static_cast<std::uint32_t>(std::lround(65535.0f * links.weight(1, s)));
  EXPECT_EQ(sum, 65535u);
  EXPECT_EQ(links.upoint(1, 1), 65535u);
  EXPECT_EQ(links.upoint(1, 3), 9u);
  EXPECT_NEAR(links.weight(1, 0), 0.5f, 0x1p-14f);
  EXPECT_NEAR(links.weight(1, 1), 0.3f, 0x1p-17f);
  EXPECT_GT(links.weight(1, 3), 0.0f);
  EXPECT_FALSE(links.has_links(2));  // slot 0 carries no weight: as the float links read
  EXPECT_EQ(links.weight(2, 1), 1.0f);
  EXPECT_EQ(links.weight(2, 2), 0.0f);
}

// keep_only: the kept entries answer as before, the others keep has_links() alone (no slots,
// no wall), and nothing more can be set.
TEST(DcpUPoints, EntryLinksKeepOnlyDropsTheOthersSlotsButNotTheirLinkedFlag) {
  ilf::EntryLinks links(200);
  for (std::size_t e = 0; e < 200; e += 2) {
    links.set(e, {{static_cast<std::uint32_t>(e), 1, 0, 0}, {0.75f, 0.25f, 0.0f, 0.0f}});
    links.set_wall(e, 1.0f + static_cast<float>(e), static_cast<int>(e % 7));
  }
  links.keep_only([](std::size_t e) { return e % 10 == 0; });
  for (std::size_t e = 0; e < 200; ++e) {
    EXPECT_EQ(links.has_links(e), e % 2 == 0) << e;
    EXPECT_EQ(links.kept(e), e % 10 == 0) << e;
    if (e % 10 == 0) {
      EXPECT_EQ(links.upoint(e, 0), e);
      EXPECT_NEAR(links.weight(e, 0), 0.75f, 0x1p-14f);
      EXPECT_EQ(links.distance(e), 1.0f + static_cast<float>(e));
      EXPECT_EQ(links.surface(e), static_cast<int>(e % 7));
    } else {
      EXPECT_EQ(links.weight(e, 0), 0.0f) << e;
      EXPECT_TRUE(std::isinf(links.distance(e))) << e;
      EXPECT_EQ(links.surface(e), -1) << e;
    }
  }
  EXPECT_THROW(links.set(1, {}), std::logic_error);
  EXPECT_THROW(links.keep_only([](std::size_t) { return true; }), std::logic_error);
}

TEST(DcpSolve, ClusteredBouncesMatchTheClosedRoomAndTheExactSolve) {
  Scene room = load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/simple-room/scene.json");
  room.lights.clear();
  const EmbreeDevice device;
  const RenderScene rs(device, room);
  const auto up = ilf::sample_upoints(rs.scene(), 512, 1);
  const ilf::FormFactors g(up, rs, 1, 1);
  const ilf::Clusters clusters(up, g, 16, 1);
  ASSERT_GT(clusters.size(), 8u);
  ilf::SolveOptions converge;
  converge.max_bounces = 60;
  converge.tolerance = 1e-8f;
  const std::vector<Rgb> albedo(up.size(), Rgb(0.5f, 0.25f, 0.75f));
  std::vector<Rgb> exact, clustered;
  const std::vector<Rgb> uniform(up.size(), Rgb(1.0f));
  ilf::solve_radiance(g, nullptr, albedo, uniform, converge, exact);
  ilf::solve_radiance(g, &clusters, albedo, uniform, converge, clustered);
  const Rgb expected = albedo[0] / kPi / (Rgb(1.0f) - albedo[0]);
  for (std::size_t j = 0; j < up.size(); ++j) {
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(exact[j][c], expected[c], 2e-3f * expected[c]) << j;
      EXPECT_NEAR(clustered[j][c], expected[c], 2e-3f * expected[c]) << j;
    }
  }
  // A pool on the floor.
  std::vector<Rgb> pool(up.size(), Rgb(0.0f));
  for (std::size_t j = 0; j < up.size(); ++j)
    if (up[j].normal.y > 0.5f && std::hypot(up[j].position.x, up[j].position.z) < 3.0f)
      pool[j] = Rgb(10.0f);
  const int bounces = ilf::solve_radiance(g, nullptr, albedo, pool, converge, exact);
  EXPECT_EQ(ilf::solve_radiance(g, &clusters, albedo, pool, converge, clustered), bounces);
  double sum_exact = 0.0, sum_clustered = 0.0, sum_sq = 0.0;
  for (std::size_t j = 0; j < up.size(); ++j) {
    ASSERT_TRUE(is_finite(clustered[j]));
    sum_exact += luminance(exact[j]), sum_clustered += luminance(clustered[j]);
    const double d = luminance(clustered[j]) - luminance(exact[j]);
    sum_sq += d * d;
  }
  // Measured: 0.33 % less flux, 1.6 % RMS per patch (the same as bounce by bounce at the
  // patches, which this solve did before it bounced between the clusters).
  EXPECT_NEAR(sum_clustered / sum_exact, 1.0, 5e-3);
  const double n = static_cast<double>(up.size());
  EXPECT_LT(std::sqrt(sum_sq / n) / (sum_exact / n), 0.02);
}

TEST(DcpFormFactors, ClosedRoomGathersTheWholeHemisphereAndAnOpenOneWhatItSees) {
  Scene room = load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/simple-room/scene.json");
  room.lights.clear();
  const auto row_sums = [](const Scene& scene, std::vector<ilf::UPoint>& up) {
    const EmbreeDevice device;
    const RenderScene rs(device, scene);
    up = ilf::sample_upoints(rs.scene(), 1024, 1);
    const ilf::FormFactors g(up, rs, 1, 1);
    std::vector<double> sums;
    for (std::size_t j = 0; j < up.size(); ++j) {
      double sum = 0.0;
      for (std::size_t k = 0; k < up.size(); ++k) {
        EXPECT_GE(g.row(j)[k], 0.0f);
        sum += g.row(j)[k];
      }
      EXPECT_EQ(g.row(j)[j], 0.0f);
      sums.push_back(sum / kPi);
    }
    return sums;
  };
  std::vector<ilf::UPoint> up;
  // Closed: every patch's hemisphere is covered, also at the room's edges and corners, where
  // the pairs alone gather as little as 40 %.
  for (const double s : row_sums(room, up))
    EXPECT_NEAR(s, 1.0, 1e-3);
  // Without the ceiling, the middle of the 14 × 14 m floor sees the 6 m high walls over
  // 1 − F(opening) of its hemisphere: 0.372 at the centre, 0.378 averaged within 1.5 m (the
  // point-to-parallel-rectangle form factor).
  std::erase_if(room.surfaces, [](const Surface& f) { return f.name == "ceiling"; });
  const std::vector<double> open = row_sums(room, up);
  double sum = 0.0;
  int n = 0;
  for (std::size_t j = 0; j < up.size(); ++j) {
    if (up[j].normal.y < 0.5f || std::hypot(up[j].position.x, up[j].position.z) > 1.5f) continue;
    sum += open[j];
    ++n;
  }
  ASSERT_GT(n, 5);
  EXPECT_NEAR(sum / n, 0.378, 0.03);
}

// The 16-bit store of the form factors and the views' albedo: IEEE half bits, each value
// within 2^-11 of itself, 0 below 2^-14 and at NaN, the largest half at and beyond it.
TEST(DcpHalf, KeepsEachValueWithinItsPrecision) {
  EXPECT_EQ(ilf::to_half(0.0f), 0u);
  EXPECT_EQ(ilf::to_half(0x1p-15f), 0u);
  EXPECT_EQ(ilf::to_half(std::nanf("")), 0u);
  EXPECT_EQ(ilf::to_half(1.0f), 0x3C00u);  // IEEE half 1.0
  EXPECT_EQ(ilf::to_half(0x1p-14f), 0x0400u);
  EXPECT_EQ(ilf::from_half(ilf::to_half(1e9f)), 65504.0f);
  Rng rng(7, 0);
  std::uint16_t previous = 0;
  for (int i = 0; i < 100000; ++i) {
    const float x = std::exp2(-14.0f + 29.0f * static_cast<float>(i) / 100000.0f) *
                    (1.0f + 0.01f * rng.uniform());
    const std::uint16_t h = ilf::to_half(x);
    EXPECT_LE(std::abs(ilf::from_half(h) - x), 0x1p-11f * x) << x;
    EXPECT_EQ(ilf::from_half_shifted(h) * ilf::kHalfShift, ilf::from_half(h));
    if (i % 100 == 0) {  // increasing x (steps of 1 %): never a smaller half
      EXPECT_GE(h, previous) << x;
      previous = h;
    }
  }
}

// The views' albedo in RGB9E5: every channel within 2^-9 of the largest (half a mantissa step
// of the shared exponent) where that is at least 2^-15, 0 at 0, NaN and negatives, the largest
// value at and beyond it.
TEST(DcpHalf, Rgb9e5KeepsEachChannelWithinTheLargestsPrecision) {
  EXPECT_EQ(ilf::from_rgb9e5(ilf::to_rgb9e5(0.0f, 0.0f, 0.0f))[0], 0.0f);
  const std::array<float, 3> bad = ilf::from_rgb9e5(ilf::to_rgb9e5(std::nanf(""), -1.0f, 0.5f));
  EXPECT_EQ(bad[0], 0.0f);
  EXPECT_EQ(bad[1], 0.0f);
  EXPECT_EQ(bad[2], 0.5f);
  EXPECT_EQ(ilf::from_rgb9e5(ilf::to_rgb9e5(1e9f, 0.0f, 0.0f))[0], 65408.0f);
  EXPECT_EQ(ilf::from_rgb9e5(ilf::to_rgb9e5(1.0f, 0.25f, 0.75f))[2], 0.75f);  // exact
  Rng rng(11, 0);
  for (int i = 0; i < 100000; ++i) {
    const float top = std::exp2(-15.0f + 30.0f * rng.uniform());  // the exponent's normal range
    const std::array<float, 3> c = {top * rng.uniform(), top, top * rng.uniform()};
    const std::array<float, 3> back = ilf::from_rgb9e5(ilf::to_rgb9e5(c[0], c[1], c[2]));
    for (int k = 0; k < 3; ++k)
      ASSERT_LE(std::abs(back[k] - c[k]), 0x1p-9f * top) << c[k] << " of " << top;
  }
}

// A captured simple-room at low resolution, built with the scene's own light as its model.
struct CapturedRoom {
  Scene room;
  std::shared_ptr<const ilf::Ilf> ilf;
  CapturedRoom() {
    const test::RoomProbes probes("simple-room", {32, 16, 8, 1});
    room = probes.scene;
    ilf::BuildOptions opts;
    opts.representation = ilf::Representation::Table;
    opts.face_res = 8;
    opts.dir_res = 8;
    ilf = std::make_shared<const ilf::Ilf>(
        ilf::build_ilf(probes.grid({2, 1, 2}), room, room.lights, opts));
  }
};

const CapturedRoom& captured_room() {
  static const CapturedRoom room;
  return room;
}

ilf::DcpOptions small_options() {
  ilf::DcpOptions o;
  o.upoints = 512;
  return o;
}

LightState state_of(const nlohmann::json& j, const ilf::Dcp& dcp) {
  return parse_light_state(j, dcp.lights_scene());
}

std::vector<Rgb> materialized(const ilf::Dcp& dcp) {
  return dcp.snapshot().materialize().table;
}

// The entries the capture measured, those it filled in over a lamp (kHitFilled) zeroed: DCP
// predicts those from its model, not from the fill.
std::vector<Rgb> measured(std::vector<Rgb> table, const ilf::Ilf& capture) {
  for (std::size_t e = 0; e < table.size(); ++e)
    if ((capture.hits[e].flags & ilf::kHitFilled) != 0) table[e] = Rgb(0.0f);
  return table;
}

TEST(Dcp, CapturedStateReproducesTheTable) {
  const CapturedRoom& c = captured_room();
  Progress progress;
  ilf::DcpOptions options = small_options();
  options.progress = &progress;
  const ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), options);
  EXPECT_EQ(progress.done(), progress.total());  // every stage of the precompute counted
  EXPECT_GT(progress.total(), 0u);
  const auto& report = dcp.precompute_report();
  EXPECT_EQ(report.upoints, 512u);
  EXPECT_GT(report.observed, 256u);
  EXPECT_GT(report.rays, 0u);
  EXPECT_LT(
      max_relative_difference(measured(materialized(dcp), *c.ilf), measured(c.ilf->table, *c.ilf)),
      1e-5f);
  // The filled-in entries (the ceiling around the spot, seen past it) follow the model.
  const ilf::Snapshot snapshot = dcp.snapshot();
  std::size_t filled = 0;
  for (std::size_t e = 0; e < c.ilf->table.size(); ++e) {
    if ((c.ilf->hits[e].flags & ilf::kHitFilled) == 0) continue;
    ++filled;
    EXPECT_EQ(snapshot.entry(e), glm::max(snapshot.model(e), Rgb(0.0f))) << e;
  }
  EXPECT_GT(filled, 0u);
  EXPECT_GT(report.viewed_entries, report.linked_entries / 2);  // read through the views
  for (const Rgb& a : dcp.albedo()) {
    EXPECT_GE(a.r, 0.0f);
    EXPECT_LE(max_component(a), 0.95f);
  }
}

// A room captured by 2×1×2 direct-light-only probes (32×16 pixels, 256 spp), its ILF, and the
// surfaces DCP sees, with UPoints and entry links: what the capture's views replay.
struct DirectCapture {
  test::RoomProbes room;
  std::vector<LightProbe> probes;
  ilf::Ilf ilf;
  Scene surfaces;
  RenderScene rs;
  std::vector<ilf::UPoint> upoints;
  ilf::EntryLinks links;

  DirectCapture(const std::string& name, int face_res,
                ilf::Representation representation = ilf::Representation::Table)
      : room(name, {32, 16, 256, 3}),
        probes(render_direct(room)),
        ilf(ilf::build_ilf(probes, room.scene, room.scene.lights,
                           options(face_res, representation))),
        surfaces(without_lights(room.scene)),
        rs(room.device, surfaces),
        upoints(ilf::sample_upoints(surfaces, 2048, 1)),
        links(ilf.atlas != nullptr ? ilf::link_texels(*ilf.atlas, upoints)
                                   : ilf::link_entries(ilf.layout, rs, upoints)) {}

  // The scene's albedo at each UPoint.
  std::vector<Rgb> albedo() const {
    std::vector<Rgb> out;
    for (const ilf::UPoint& u : upoints)
      out.push_back(
          room.scene.materials[room.scene.surfaces[u.surface].material]->diffuse_albedo(Vec2(0)));
    return out;
  }
  // The scene's lights' first bounce per probe pixel, through views at the scene's albedo.
  std::vector<Rgb> replay(ilf::CaptureViews& views, int light_samples = 1) const {
    views.link_upoints(upoints);
    views.set_albedo(albedo());
    std::vector<Rgb> out(views.pixel_count(), Rgb(0.0f));
    for (const Light& l : room.scene.lights) {
      const std::vector<Rgb> f = views.first_bounce(l, rs, light_samples, 1);
      for (std::size_t p = 0; p < f.size(); ++p)
        out[p] += l.scaled_emission() / l.emission * f[p];
    }
    return out;
  }

 private:
  static std::vector<LightProbe> render_direct(const test::RoomProbes& room) {
    PathTracerOptions first_bounce;
    first_bounce.max_depth = 1;
    const PathTracer direct(room.render, room.black, first_bounce);
    std::vector<LightProbe> out;
    const auto positions = capture::probe_grid(room.scene.capture_region, {2, 1, 2});
    for (std::size_t i = 0; i < positions.size(); ++i) {
      LightProbe p;
      p.id = static_cast<int>(i);
      p.position = positions[i];
      p.image = capture::render_probe(direct, positions[i], room.settings, i);
      out.push_back(std::move(p));
    }
    return out;
  }
  static ilf::BuildOptions options(int face_res, ilf::Representation representation) {
    ilf::BuildOptions opts;
    opts.representation = representation;
    opts.face_res = face_res;
    opts.dir_res = 8;
    return opts;
  }
  static Scene without_lights(Scene scene) {
    scene.lights.clear();
    return scene;
  }
};

// The capture's views replayed for the scene's lights, with the scene's true albedo, give
// what direct-light-only probes record, pixel by pixel: the same footprints, the same blur.
TEST(CaptureViews, ReplayedFirstBounceMatchesADirectLightOnlyCapture) {
  const DirectCapture c("simple-room", 8);
  const Scene& room = c.room.scene;
  const std::vector<LightProbe>& probes = c.probes;
  const std::vector<ilf::UPoint>& upoints = c.upoints;
  // 4 and 8 wall points per pixel side (the pixels whose four corners frame a pool seen at a
  // grazing angle: DcpAccuracy.MoveWithinItsBoundWhenTheNoiseIsLow).
  for (const int subsamples : {4, 8}) {
    SCOPED_TRACE(subsamples);
    ilf::CaptureViews views(c.ilf, c.rs, c.links, subsamples);
    ASSERT_EQ(views.pixel_count(), probes.size() * 32 * 16);
    EXPECT_GT(views.viewed_entries(), 0u);
    const std::vector<Rgb> replay = c.replay(views);  // sets the albedo
    // A closed room: every wall point of every pixel meets a surface, so a field of ones is
    // recorded as one everywhere.
    const std::vector<Rgb> ones = views.gather(std::vector<Rgb>(upoints.size(), Rgb(1.0f)));
    ASSERT_EQ(ones.size(), views.pixel_count());
    for (const Rgb& v : ones)
      ASSERT_NEAR(v.g, 1.0f, 1e-3f);
    double sum_ref = 0.0, sum_replay = 0.0, sq = 0.0, max_ref = 0.0;
    std::size_t n = 0;
    for (std::size_t k = 0; k < probes.size(); ++k) {
      for (int y = 0; y < 16; ++y) {
        for (int x = 0; x < 32; ++x) {
          // Pixels that see (part of) a lamp are not wall.
          const Vec3 d = probes[k].pixel_direction(x, y);
          bool lamp = false;
          for (const Light& l : room.lights) {
            const Vec3 to = glm::normalize(l.position - probes[k].position);
            lamp |= std::acos(std::clamp(glm::dot(d, to), -1.0f, 1.0f)) < 1.5f * 2.0f * kPi / 32.0f;
          }
          if (lamp) continue;
          const float ref = luminance(probes[k].image.at(x, y));
          const float got = luminance(replay[k * 512 + y * 32 + x]);
          sum_ref += ref;
          sum_replay += got;
          max_ref = std::max<double>(max_ref, ref);
          sq += (got - ref) * (got - ref);
          ++n;
        }
      }
    }
    ASSERT_GT(sum_ref, 0.0);
    EXPECT_NEAR(sum_replay / sum_ref, 1.0, 0.03);
    // Per pixel within the render's noise: the pool's edge pixels differ by up to 10 %, the
    // RMSE is 0.6 % of the brightest wall pixel (one wall point per pixel instead: 4.8 %).
    EXPECT_LT(std::sqrt(sq / n) / max_ref, 0.01);
  }
}

// Behind uneven-room's pillars lie wall points that no probe sees; ilf::build records the
// nearest probes' view along such an entry's line instead, and the views replay that view.
TEST(CaptureViews, WallPointsNoProbeSeesReplayTheViewAlongTheLine) {
  const DirectCapture c("uneven-room", 16);
  const Scene& scene = c.room.scene;
  const ilf::Ilf& ilf = c.ilf;
  const ilf::EntryLinks& links = c.links;
  ilf::CaptureViews views(ilf, c.rs, links, 4);
  EXPECT_THROW(views.set_albedo(c.albedo()), std::logic_error);  // before link_upoints
  const std::vector<Rgb> replay = c.replay(views);
  const std::vector<Rgb> albedo = c.albedo();
  views.drop_point_links();
  EXPECT_THROW(views.set_albedo(albedo), std::logic_error);
  EXPECT_EQ(views.gather(albedo).size(), views.pixel_count());  // the pixels' links stay
  // The capture's value, the replay and the first bounce at the entry's own (hidden) wall
  // point, over the unseen entries.
  std::vector<Rgb> captured, replayed, own;
  const std::vector<Rgb> own_pixels = [&] {
    std::vector<Rgb> e(c.upoints.size(), Rgb(0.0f));
    for (const Light& l : scene.lights) {
      const std::vector<Rgb> d = ilf::direct_irradiance(l, c.upoints, c.rs, 1, 1);
      for (std::size_t k = 0; k < e.size(); ++k)
        e[k] += l.scaled_emission() / l.emission * albedo[k] * d[k] * (1.0f / kPi);
    }
    return e;
  }();
  std::size_t unseen = 0;
  for (std::size_t e = 0; e < ilf.table.size(); ++e) {
    if (!views.unseen(e)) continue;
    ++unseen;
    ASSERT_TRUE(views.viewed(e));
    if (!ilf.hits[e].measured_wall()) continue;
    captured.push_back(ilf.table[e]);
    replayed.push_back(views.blend(replay, e, ilf::entry_line(ilf, e, links.distance(e))));
    Rgb at(0.0f);
    for (int q = 0; q < ilf::kLinks; ++q)
      if (links.weight(e, q) > 0.0f) at += links.weight(e, q) * own_pixels[links.upoint(e, q)];
    own.push_back(at);
  }
  EXPECT_EQ(views.unseen_entries(), unseen);
  ASSERT_GT(captured.size(), 30u);
  const ilf::ErrorMetrics m = ilf::compare(replayed, captured);
  const ilf::ErrorMetrics hidden = ilf::compare(own, captured);
  std::printf("%zu unseen entries; NRMSE against the capture: replayed %.3f, own point %.3f\n",
              unseen, m.nrmse_luma, hidden.nrmse_luma);
  // 0.06-0.21 over eight capture seeds (0.13 on this one), against 3.0 at the own point.
  EXPECT_LT(m.nrmse_luma, 0.3);
  EXPECT_GT(hidden.nrmse_luma, 3.0 * m.nrmse_luma);
}

// Atlas texels no probe sees (the studio's table front, the floor behind it, from 2×1×2 probes)
// are replayed at their own wall point: their first bounce is the direct light there, as a
// first-bounce path trace finds it (two traces differ by their noise), where the UPoints
// around them blur it over their spacing.
TEST(CaptureViews, AtlasTexelsNoProbeSeesReplayTheirOwnWallPoint) {
  const DirectCapture c("studio", 16, ilf::Representation::Atlas);
  const ilf::SurfaceAtlas& atlas = *c.ilf.atlas;
  ilf::CaptureViews views(c.ilf, c.rs, c.links, 4);
  ASSERT_GT(views.own_view_entries(), 200u);
  EXPECT_EQ(views.pixel_count(),
            c.probes.size() * 32 * 16 + views.own_view_entries() + views.own_point_entries());
  const std::vector<Rgb> replay = c.replay(views, 16);
  const std::vector<Rgb> albedo = c.albedo();
  std::vector<Rgb> upoint_direct(c.upoints.size(), Rgb(0.0f));
  for (const Light& l : c.room.scene.lights) {
    const std::vector<Rgb> d = ilf::direct_irradiance(l, c.upoints, c.rs, 4, 1);
    for (std::size_t k = 0; k < d.size(); ++k)
      upoint_direct[k] += l.scaled_emission() / l.emission * albedo[k] * d[k] * (1.0f / kPi);
  }
  PathTracerOptions first_bounce;
  first_bounce.max_depth = 1;
  const PathTracer truth(c.room.render, c.room.black, first_bounce);
  std::vector<Rgb> traced, own, interpolated, traced2;
  std::size_t own_texels = 0;
  test::for_each_texel(
      atlas, [&](const ilf::AtlasChart& chart, std::uint32_t i, std::uint32_t j, std::uint64_t t) {
        if (!views.own_view(t)) return;
        ASSERT_TRUE(views.viewed(t));
        if (own_texels++ % 7 != 0) return;                    // every seventh: ~220 path traces
        const auto ray = test::texel_ray(c.rs, chart, i, j);  // facing as modelled
        if (!ray) return;
        Rng rng(t, 1);
        traced.push_back(test::mean_radiance(truth, *ray, 1024, rng));
        traced2.push_back(test::mean_radiance(truth, *ray, 1024, rng));
        own.push_back(views.blend(replay, t, ilf::entry_line(c.ilf, t, INFINITY)));
        Rgb at(0.0f);
        for (int q = 0; q < ilf::kLinks; ++q)
          if (c.links.weight(t, q) > 0.0f)
            at += c.links.weight(t, q) * upoint_direct[c.links.upoint(t, q)];
        interpolated.push_back(at);
      });
  EXPECT_EQ(own_texels, views.own_view_entries());
  ASSERT_GT(traced.size(), 100u);
  const ilf::ErrorMetrics m = ilf::compare(own, traced);
  const ilf::ErrorMetrics upoints = ilf::compare(interpolated, traced);
  const ilf::ErrorMetrics floor = ilf::compare(traced2, traced);
  std::printf(
      "%zu texels at their own point, %zu traced: NRMSE %.3f (UPoints' %.3f; two traces "
      "%.3f)\n",
      own_texels, traced.size(), m.nrmse_luma, upoints.nrmse_luma, floor.nrmse_luma);
  EXPECT_LT(m.nrmse_luma, 1.2 * floor.nrmse_luma);    // 0.072 against 0.080 measured
  EXPECT_LT(m.nrmse_luma, 0.5 * upoints.nrmse_luma);  // 0.284
}

// A floor patch of simple-room inside the spot's pool (its cone meets the floor 1.5 m from the
// axis), seen by every probe, that every probe's mask covers, as a
// photographer standing there would be masked out of every ball: the probe pixels whose
// footprint (a 9 × 9 grid of directions, edges included) meets the patch are unmeasured.
struct MaskedPatch {
  Vec3 lo{-0.9f, -0.1f, -0.9f}, hi{0.9f, 0.1f, 0.9f};

  // Whether wall point y lies inside the patch shrunk by margin (m).
  bool inside(const Vec3& y, float margin = 0.0f) const {
    return y.x > lo.x + margin && y.x < hi.x - margin && y.y > lo.y && y.y < hi.y &&
           y.z > lo.z + margin && y.z < hi.z - margin;
  }
  // Every probe's pixels that see the patch marked unmeasured; their values garbage, a
  // thousand times brighter than any wall.
  std::vector<LightProbe> mask(std::vector<LightProbe> probes, const RenderScene& rs) const {
    for (LightProbe& p : probes) {
      const int w = p.image.width, h = p.image.height;
      p.valid.assign(p.image.size(), 1);
      for (int y = 0; y < h; ++y) {
        for (int x = 0; x < w; ++x) {
          bool sees = false;
          for (int j = 0; j < 9 && !sees; ++j) {
            for (int i = 0; i < 9 && !sees; ++i) {
              const Vec3 d =
                  p.orientation * latlong_direction(Vec2((x + i / 8.0f) / w, (y + j / 8.0f) / h));
              const auto hit = rs.intersect(Ray{p.position, d, 0.0f, INFINITY});
              sees = hit && inside(hit->p);
            }
          }
          if (!sees) continue;
          p.valid[static_cast<std::size_t>(y) * w + x] = 0;
          p.image.at(x, y) = Rgb(1e4f);
        }
      }
    }
    return probes;
  }
  // A field over the views' pixels (probe-major, own views after the probes): 1 where a pixel
  // measured, 1e6 where it is masked.
  static std::vector<Rgb> marked(const ilf::CaptureViews& views,
                                 std::span<const LightProbe> probes) {
    std::vector<Rgb> out(views.pixel_count(), Rgb(1.0f));
    std::size_t offset = 0;
    for (const LightProbe& p : probes) {
      for (std::size_t q = 0; q < p.valid.size(); ++q)
        if (p.valid[q] == 0) out[offset + q] = Rgb(1e6f);
      offset += p.image.size();
    }
    return out;
  }
};

// The lights' first bounce at floor point y (albedo 0.5, facing up; the patch is unshadowed),
// by their closed form.
Rgb first_bounce_on_floor(const Scene& room, const Vec3& y) {
  Rgb e(0.0f);
  for (const Light& l : room.lights)
    e += l.scaled_emission() * ilf::irradiance_factor(l, y, Vec3(0, 1, 0));
  return Rgb(0.5f) * e * (1.0f / kPi);
}

ilf::BuildOptions coarse_build(ilf::Representation representation) {
  ilf::BuildOptions opts;
  opts.representation = representation;
  opts.face_res = 8;
  opts.dir_res = 8;
  return opts;
}

// Wall points only masked pixels see are unmeasured, never black: ilf::build counts them and
// flags them (kHitFilled / no kTexelMeasured), the capture's views never replay a masked pixel,
// and such an entry or texel is replayed at its own wall point, lit as the light's closed form
// says.
TEST(CaptureViews, WallPointsOnlyMaskedPixelsSeeAreUnmeasuredNotBlack) {
  const DirectCapture c("simple-room", 8);
  const MaskedPatch patch;
  const std::vector<LightProbe> masked = patch.mask(c.probes, c.rs);
  std::size_t masked_pixels = 0;
  for (const LightProbe& p : masked)
    masked_pixels += static_cast<std::size_t>(std::count(p.valid.begin(), p.valid.end(), 0));
  ASSERT_GT(masked_pixels, 4u * 4u);
  const Scene& room = c.room.scene;

  // The table: the entries whose line ends inside the patch.
  ilf::BuildReport report;
  const ilf::Ilf table =
      ilf::build_ilf(masked, room, room.lights, coarse_build(ilf::Representation::Table), &report);
  ilf::CaptureViews tv(table, c.rs, c.links, 4);
  const std::vector<Rgb> treplay = c.replay(tv, 16);
  std::vector<Rgb> town, texpected;
  std::size_t inside = 0;
  for (std::size_t e = 0; e < table.table.size(); ++e) {
    if (table.hits[e].kind != ilf::HitKind::Wall || !std::isfinite(c.links.distance(e))) continue;
    if (!patch.inside(ilf::entry_line(table, e, c.links.distance(e)).wall, 0.25f)) continue;
    ++inside;
    EXPECT_FALSE(table.measured_sample(e)) << e;
    EXPECT_TRUE(table.estimated_sample(e)) << e;  // DCP takes its model there
    EXPECT_TRUE(tv.own_view(e)) << e;             // replayed at its wall point, not the garbage
    EXPECT_LT(max_component(table.table[e]), 1e3f) << e;  // filled from measured neighbours
    town.push_back(tv.blend(treplay, e, ilf::entry_line(table, e, c.links.distance(e))));
    texpected.push_back(
        first_bounce_on_floor(room, ilf::entry_line(table, e, c.links.distance(e)).wall));
  }
  ASSERT_GT(inside, 20u);
  EXPECT_GE(report.masked_entries, inside);
  EXPECT_LE(report.masked_entries, report.filled_entries);
  EXPECT_EQ(table.provenance["entries"]["masked"], report.masked_entries);
  EXPECT_EQ(tv.masked_entries(), report.masked_entries);  // the build's views, replayed
  const std::vector<Rgb> field = MaskedPatch::marked(tv, masked);
  for (std::size_t e = 0; e < table.table.size(); ++e)
    if (tv.viewed(e)) {
      ASSERT_LE(max_component(tv.blend(field, e, ilf::entry_line(table, e, c.links.distance(e)))),
                1.0f + 1e-3f)
          << e;
    }

  // The atlas: the texels inside the patch.
  ilf::BuildReport areport;
  const ilf::Ilf atlas_ilf =
      ilf::build_ilf(masked, room, room.lights, coarse_build(ilf::Representation::Atlas), &areport);
  const ilf::SurfaceAtlas& atlas = *atlas_ilf.atlas;
  const ilf::EntryLinks alinks = ilf::link_texels(atlas, c.upoints);
  ilf::CaptureViews av(atlas_ilf, c.rs, alinks, 4);
  const std::vector<Rgb> replay = c.replay(av, 16);
  std::vector<Rgb> own, expected;
  test::for_each_texel(
      atlas, [&](const ilf::AtlasChart& chart, std::uint32_t i, std::uint32_t j, std::uint64_t t) {
        const Vec3 y = chart.texel_point(i, j);
        if (!(atlas.flags[t] & ilf::kTexelRead) || !patch.inside(y, 0.25f)) return;
        EXPECT_FALSE(atlas_ilf.measured_sample(t)) << t;
        EXPECT_TRUE(av.own_view(t)) << t;
        EXPECT_LT(max_component(atlas.radiance[t]), 1e3f) << t;
        own.push_back(av.blend(replay, t, ilf::entry_line(atlas_ilf, t, INFINITY)));
        expected.push_back(first_bounce_on_floor(room, y));
      });
  ASSERT_GT(own.size(), 10u);
  EXPECT_GE(areport.atlas.masked_only, own.size());
  EXPECT_GE(av.masked_entries(), own.size());
  EXPECT_LE(av.masked_entries(), areport.atlas.masked_only);
  const ilf::ErrorMetrics m = ilf::compare(own, expected);
  const ilf::ErrorMetrics tm = ilf::compare(town, texpected);
  std::printf(
      "%zu masked table entries (%zu in the patch), %zu masked texels (%zu in the patch): "
      "replayed at their own point, NRMSE %.3f (table) and %.3f (atlas) against the closed "
      "form\n",
      report.masked_entries, inside, areport.atlas.masked_only, own.size(), tm.nrmse_luma,
      m.nrmse_luma);
  EXPECT_LT(tm.nrmse_luma, 0.05);
  EXPECT_LT(m.nrmse_luma, 0.05);
  const std::vector<Rgb> afield = MaskedPatch::marked(av, masked);
  for (std::uint64_t t = 0; t < atlas.texel_count(); ++t)
    if (av.viewed(t)) {
      ASSERT_LE(max_component(av.blend(afield, t, ilf::entry_line(atlas_ilf, t, INFINITY))),
                1.0f + 1e-3f)
          << t;
    }
}

// DCP on a capture whose probes all mask a floor patch: at the captured state the entries only
// masked pixels see take DCP's model, their own wall point replayed, not black and not the
// masked garbage: the floor's radiance there as a path trace finds it, within DCP's own error,
// where the capture's blurred entries read the pool's centre darker. Over three captures'
// noise (the model rests on the floor's albedo, fitted from noisy pixels).
TEST(Dcp, EntriesOnlyMaskedPixelsSeeFollowTheModelNotBlack) {
  for (const std::uint64_t seed : {1, 2, 3}) {
    SCOPED_TRACE(seed);
    const test::RoomProbes probes("simple-room", {32, 16, 8, seed});
    const Scene& room = probes.scene;
    const std::vector<LightProbe> clean = probes.grid({2, 1, 2});
    Scene surfaces = room;
    surfaces.lights.clear();
    const RenderScene rs(probes.device, surfaces);
    const MaskedPatch patch;
    const ilf::BuildOptions opts = coarse_build(ilf::Representation::Table);
    const ilf::Ilf unmasked = ilf::build_ilf(clean, room, room.lights, opts);
    const auto masked = std::make_shared<const ilf::Ilf>(
        ilf::build_ilf(patch.mask(clean, rs), room, room.lights, opts));
    const ilf::Dcp dcp(masked, room, current_light_state(room), small_options());
    EXPECT_GT(dcp.precompute_report().masked_entries, 0u);
    const ilf::Snapshot snapshot = dcp.snapshot();
    const ilf::EntryLinks links =
        ilf::link_entries(masked->layout, rs, ilf::sample_upoints(surfaces, 256, 1));
    std::vector<Rgb> got, traced, captured;
    for (std::size_t e = 0; e < masked->table.size(); ++e) {
      if (masked->hits[e].kind != ilf::HitKind::Wall || !std::isfinite(links.distance(e))) continue;
      const Vec3 y = ilf::entry_line(*masked, e, links.distance(e)).wall;
      if (!patch.inside(y, 0.25f)) continue;
      EXPECT_TRUE(masked->estimated_sample(e)) << e;
      got.push_back(snapshot.entry(e));
      captured.push_back(unmasked.table[e]);
      Rng rng(e, 3);
      traced.push_back(test::mean_radiance(
          probes.tracer, Ray{y + Vec3(0, 0.01f, 0), Vec3(0, -1, 0), 0.0f, INFINITY}, 256, rng));
    }
    ASSERT_GT(got.size(), 20u);
    const auto ratio = [](const std::vector<Rgb>& a, const std::vector<Rgb>& b) {
      double sa = 0.0, sb = 0.0;
      for (std::size_t k = 0; k < a.size(); ++k)
        sa += luminance(a[k]), sb += luminance(b[k]);
      return sa / sb;
    };
    const ilf::ErrorMetrics m = ilf::compare(got, traced);
    const ilf::ErrorMetrics c = ilf::compare(captured, traced);
    std::printf(
        "capture seed %llu: %zu entries only masked pixels see, against a path trace of the "
        "floor: DCP's model %.3f (NRMSE %.3f), the unmasked capture %.3f (NRMSE %.3f)\n",
        static_cast<unsigned long long>(seed), got.size(), ratio(got, traced), m.nrmse_luma,
        ratio(captured, traced), c.nrmse_luma);
    // Over capture seeds 1..8: 0.80..1.02 (NRMSE 0.02..0.20; 0.94..0.96 on these three); the
    // unmasked capture 0.56..0.71 (0.30..0.44), its pixels' footprints spreading the pool.
    EXPECT_NEAR(ratio(got, traced), 1.0, 0.2);
    EXPECT_LT(m.nrmse_luma, 0.2);
    EXPECT_LT(m.nrmse_luma, c.nrmse_luma);
  }
}

// The rounds against blur converge: by the fifth round each surface's mean albedo moves by
// under 0.05. On the capture whose probes mask the pool's centre, the floor's albedo is fitted
// where later bounces dominate, which grow as ρ² and faster: a step of seen/model overshot
// there, the rounds swung wider each time, and the fifth moved the floor's albedo by 0.24.
TEST(Dcp, AlbedoRoundsConverge) {
  const test::RoomProbes probes("simple-room", {32, 16, 8, 1});
  Scene surfaces = probes.scene;
  surfaces.lights.clear();
  const RenderScene rs(probes.device, surfaces);
  const auto masked = std::make_shared<const ilf::Ilf>(
      ilf::build_ilf(MaskedPatch{}.mask(probes.grid({2, 1, 2}), rs), probes.scene,
                     probes.scene.lights, coarse_build(ilf::Representation::Table)));
  std::map<int, std::map<int, double>> mean;  // per round count, per surface
  for (const int rounds : {4, 5}) {
    ilf::DcpOptions o = small_options();
    o.albedo_rounds = rounds;
    const ilf::Dcp dcp(masked, probes.scene, current_light_state(probes.scene), o);
    std::map<int, std::pair<double, int>> sums;
    for (std::size_t j = 0; j < dcp.albedo().size(); ++j) {
      auto& [sum, count] = sums[dcp.upoints()[j].surface];
      sum += luminance(dcp.albedo()[j]), ++count;
    }
    for (const auto& [surface, sum_count] : sums)
      mean[rounds][surface] = sum_count.first / sum_count.second;
  }
  for (const auto& [surface, after_four] : mean[4]) {
    std::printf("surface %d: mean albedo after 4 rounds %.3f, after 5 %.3f\n", surface, after_four,
                mean[5][surface]);
    // Measured over capture seeds 1-6: 0.026 at most (the old step: 0.24-0.66 on the floor).
    EXPECT_LT(std::abs(mean[5][surface] - after_four), 0.05) << surface;
  }
}

// An Ilf's capture record made in code is held to what load_ilf holds a file's to
// (tests/ilf/ilf_file_test.cpp): CaptureViews refuses it naming the field, and builds nothing.
TEST(CaptureViews, MalformedCaptureRecordIsRejectedNamingTheField) {
  const CapturedRoom& c = captured_room();
  Scene surfaces = c.room;
  surfaces.lights.clear();
  const EmbreeDevice device;
  const RenderScene rs(device, surfaces);
  const ilf::EntryLinks links =
      ilf::link_entries(c.ilf->layout, rs, ilf::sample_upoints(surfaces, 256, 1));
  ASSERT_GE(c.ilf->capture.probes.size(), 2u);
  const auto error = [&](const std::function<void(ilf::CaptureRecord&)>& edit) {
    ilf::Ilf bad = *c.ilf;
    edit(bad.capture);
    try {
      const ilf::CaptureViews views(bad, rs, links, 2);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const auto expect = [](const std::string& e, const char* field) {
    EXPECT_NE(e.find(field), std::string::npos) << "'" << field << "' not in: " << e;
  };
  expect(error([](auto& r) { r.probes[1].position.y = NAN; }), "probes[1].position");
  expect(error([](auto& r) { r.probes[0].orientation = Mat3(0.0f); }), "probes[0].orientation");
  expect(error([](auto& r) { r.probes[0].orientation[0] *= 2.0f; }), "probes[0].orientation");
  expect(error([](auto& r) { r.probes[0].width = 33; }), "probes[0].width/height");
  expect(
      error([](auto& r) { r.probes[0].height = 1'000'000'000, r.probes[0].width = 2'000'000'000; }),
      "probes[0].width/height");
  expect(error([](auto& r) { r.views_per_entry = 0; }), "views_per_entry");
  expect(error([](auto& r) { r.views_per_entry = 9; }), "views_per_entry");
  expect(error([](auto& r) { r.light_margin_pixels = -1.0f; }), "light_margin_pixels");
  expect(error([](auto& r) { r.footprint_exponent = NAN; }), "footprint_exponent");
  // Hostile mask runs: empty, past the image, overlapping, unsorted.
  const auto pixels = static_cast<std::uint32_t>(c.ilf->capture.probes[1].pixel_count());
  using Runs = std::vector<ilf::PixelRun>;
  expect(error([](auto& r) { r.probes[1].masked = Runs{{4, 0}}; }), "probes[1].masked[0]");
  expect(error([&](auto& r) {
           r.probes[1].masked = Runs{{pixels - 2, 3}};
         }),
         "probes[1].masked[0]");
  expect(error([](auto& r) {
           r.probes[1].masked = Runs{{4294967295u, 4294967295u}};
         }),
         "probes[1].masked[0]");
  expect(error([](auto& r) { r.probes[1].masked = Runs{{4, 6}, {9, 2}}; }), "probes[1].masked[1]");
  expect(error([](auto& r) { r.probes[1].masked = Runs{{40, 6}, {9, 2}}; }), "probes[1].masked[1]");
  EXPECT_EQ(error([&](auto& r) {
              r.probes[1].masked = Runs{{4, 6}, {10, 2}, {pixels - 1, 1}};
            }),
            "accepted");  // touching runs and the last pixel are fine
}

// A record without probes (an Ilf made in code) gives no views: DCP propagates from the
// UPoints alone.
TEST(Dcp, WithoutRecordedProbesReadsTheUPoints) {
  const CapturedRoom& c = captured_room();
  auto none = std::make_shared<ilf::Ilf>(*c.ilf);
  none->capture.probes.clear();
  ilf::Dcp dcp(none, c.room, current_light_state(c.room), small_options());
  EXPECT_EQ(dcp.precompute_report().viewed_entries, 0u);
  EXPECT_LT(
      max_relative_difference(measured(materialized(dcp), *c.ilf), measured(c.ilf->table, *c.ilf)),
      1e-5f);
  dcp.apply(state_of({{"lights", {{{"id", "spot"}, {"position", {2.0, 5.5, 0.0}}}}}}, dcp));
  EXPECT_TRUE(all_finite_nonnegative(materialized(dcp)));
}

// A lamp model fitted 30 % too dim: the capture's walls set its emission back, and with it
// the albedo and a move's prediction, to what the true model gives. (How near 1 the true
// model's own scale stays depends on the capture's noise: DcpAccuracy.TheExactLampModelKeeps
// ItsEmission, on a capture sized for it.)
TEST(Dcp, EmissionIsCalibratedAgainstTheWallsTheLampDoesNotLight) {
  const CapturedRoom& c = captured_room();
  auto dim = std::make_shared<ilf::Ilf>(*c.ilf);
  dim->lights.front().emission *= 0.7f;
  const LightState captured = current_light_state(c.room);
  ilf::Dcp exact(c.ilf, c.room, captured, small_options());
  ilf::Dcp calibrated(dim, c.room, captured, small_options());
  const float k_exact = exact.precompute_report().emission_scale.at(0);
  const float k_dim = calibrated.precompute_report().emission_scale.at(0);
  std::printf("emission scale: exact model %.3f, 0.7x model %.3f\n", k_exact, k_dim);
  const Rgb exact_emission = exact.lights().front().emission;
  const Rgb calibrated_emission = calibrated.lights().front().emission;
  for (int ch = 0; ch < 3; ++ch)
    EXPECT_NEAR(calibrated_emission[ch] / exact_emission[ch], 1.0f, 0.02f) << ch;
  ilf::DcpOptions off = small_options();
  off.calibrate_emission = false;
  ilf::Dcp uncalibrated(dim, c.room, captured, off);
  EXPECT_EQ(uncalibrated.lights().front().emission, dim->lights.front().emission);
  EXPECT_EQ(uncalibrated.precompute_report().emission_scale.at(0), 1.0f);

  const nlohmann::json moved = {{"lights", {{{"id", "spot"}, {"position", {4.0, 5.5, 0.0}}}}}};
  for (ilf::Dcp* dcp : {&exact, &calibrated, &uncalibrated})
    dcp->apply(state_of(moved, *dcp));
  const ilf::Ilf reference = exact.snapshot().materialize();
  const double apart =
      ilf::compare(calibrated.snapshot().materialize(), reference, true).nrmse_luma;
  std::printf(
      "moved 4 m, NRMSE against the exact model's prediction: calibrated %.4f, "
      "uncalibrated %.4f\n",
      apart, ilf::compare(uncalibrated.snapshot().materialize(), reference, true).nrmse_luma);
  EXPECT_LT(apart, 0.02);
}

TEST(Dcp, SkipsWhatTheStateDoesNotNeed) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const auto before = materialized(dcp);

  const ilf::DcpResult same = dcp.apply(state_of({{"lights", {{{"id", "spot"}}}}}, dcp));
  EXPECT_EQ(same.lights_unchanged, 1u);
  EXPECT_EQ(same.rays, 0u);

  const ilf::DcpResult dim =
      dcp.apply(state_of({{"lights", {{{"id", "spot"}, {"intensity", 0.5}}}}}, dcp));
  EXPECT_EQ(dim.lights_rescaled, 1u);
  EXPECT_EQ(dim.rays, 0u);
  EXPECT_EQ(dim.upoints_updated, 0u);
  // One light: a dim scales every wall entry by the same factor.
  const auto after = materialized(dcp);
  std::vector<Rgb> half(before.size());
  for (std::size_t e = 0; e < before.size(); ++e)
    half[e] = 0.5f * before[e];
  EXPECT_LT(max_relative_difference(after, half), 1e-5f);

  const ilf::DcpResult move =
      dcp.apply(state_of({{"lights", {{{"id", "spot"}, {"position", {2.0, 5.5, 0.0}}}}}}, dcp));
  EXPECT_EQ(move.lights_moved, 1u);
  EXPECT_GT(move.rays, 0u);
  EXPECT_GT(move.upoints_skipped, move.upoints_updated);  // a spot reaches a small pool
  EXPECT_GT(move.view_pixels_skipped, move.view_pixels_updated);
  // One shadow ray per lit UPoint and per lit pixel of the capture's views.
  EXPECT_EQ(move.rays, move.upoints_updated + move.view_pixels_updated);
}

TEST(Dcp, PredictGivesWhatApplyWouldAndChangesNothing) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const auto before = materialized(dcp);
  const LightState move = state_of(
      {{"lights", {{{"id", "spot"}, {"position", {-2.0, 5.0, 1.0}}, {"intensity", 0.7}}}}}, dcp);
  const ilf::Snapshot predicted = dcp.predict(move);
  EXPECT_EQ(materialized(dcp), before);  // the DCP is as it was
  ASSERT_EQ(predicted.lights().size(), 1u);
  EXPECT_EQ(predicted.lights()[0].position, Vec3(-2.0f, 5.0f, 1.0f));
  EXPECT_THROW(
      dcp.predict(state_of({{"lights", {{{"id", "spot"}, {"position", {0, 50, 0}}}}}}, dcp)),
      ilf::DcpError);
  dcp.apply(move);
  const ilf::Snapshot applied = dcp.snapshot();
  for (std::size_t e = 0; e < c.ilf->sample_count(); ++e)
    ASSERT_EQ(predicted.entry(e), applied.entry(e)) << e;
  EXPECT_GT(max_relative_difference(materialized(dcp), before), 0.1f);
}

TEST(Dcp, ChangeAndInverseReturnToTheOriginalAndRepeatedSolvesDoNotDrift) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const std::vector<Rgb> original(dcp.snapshot().upoint_radiance().begin(),
                                  dcp.snapshot().upoint_radiance().end());
  dcp.apply(state_of({{"lights",
                       {{{"id", "spot"},
                         {"position", {-3.0, 4.0, 2.0}},
                         {"direction", {0.3, -1.0, 0.1}},
                         {"color", {1.0, 0.2, 0.0}}}}}},
                     dcp));
  const std::vector<Rgb> moved(dcp.snapshot().upoint_radiance().begin(),
                               dcp.snapshot().upoint_radiance().end());
  EXPECT_GT(max_relative_difference(moved, original), 0.1f);
  for (int i = 0; i < 5; ++i) {  // the same state again: identical
    dcp.apply(state_of({{"lights", {{{"id", "spot"}, {"position", {-3.0, 4.0, 2.0}}}}}}, dcp));
    EXPECT_LT(max_relative_difference(dcp.snapshot().upoint_radiance(), moved), 1e-6f);
  }
  dcp.apply(state_of({{"lights",
                       {{{"id", "spot"},
                         {"position", {0.0, 5.5, 0.0}},
                         {"direction", {0.0, -1.0, 0.0}},
                         {"color", {1.0, 1.0, 1.0}}}}}},
                     dcp));
  EXPECT_LT(max_relative_difference(dcp.snapshot().upoint_radiance(), original), 1e-5f);
}

TEST(Dcp, RejectsLightsOutsideTheRoomAndKeepsItsState) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const auto before = materialized(dcp);
  try {
    dcp.apply(state_of({{"lights", {{{"id", "spot"}, {"position", {0.0, 9.0, 0.0}}}}}}, dcp));
    FAIL() << "a light above the ceiling was accepted";
  } catch (const ilf::DcpError& e) {
    EXPECT_EQ(e.field(), "lights[0].position");
    EXPECT_NE(std::string(e.what()).find("outside the room"), std::string::npos) << e.what();
  }
  EXPECT_EQ(materialized(dcp), before);
  EXPECT_EQ(dcp.lights().front().position, c.room.lights.front().position);
  EXPECT_THROW(dcp.apply(state_of({{"lights", {{{"id", "nope"}}}}}, dcp)), SceneError);
}

TEST(Dcp, LightInsideASolidIsRejected) {
  const CapturedRoom& c = captured_room();
  Scene room = c.room;
  Surface box;
  box.name = "crate";
  box.mesh = make_box(Vec3(2.5f, 0.0f, 2.5f), Vec3(3.5f, 1.0f, 3.5f));
  room.surfaces.push_back(box);
  ilf::Dcp dcp(c.ilf, room, current_light_state(room), small_options());
  try {
    dcp.apply(state_of({{"lights", {{{"id", "spot"}, {"position", {3.0, 0.5, 3.0}}}}}}, dcp));
    FAIL() << "a light inside the crate was accepted";
  } catch (const ilf::DcpError& e) {
    EXPECT_NE(std::string(e.what()).find("inside a solid"), std::string::npos) << e.what();
  }
}

TEST(Dcp, LightTouchingAWallZeroAndHugeIntensitiesStayFinite) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const ilf::DcpResult touch = dcp.apply(state_of(
      {{"lights", {{{"id", "spot"}, {"position", {0.0, 0.02, 0.0}}, {"direction", {0, 1, 0}}}}}},
      dcp));
  ASSERT_EQ(touch.warnings.size(), 1u);
  EXPECT_NE(touch.warnings[0].find("floor"), std::string::npos) << touch.warnings[0];
  EXPECT_TRUE(all_finite_nonnegative(dcp.snapshot().upoint_radiance()));
  for (const double intensity : {0.0, 1e6}) {
    dcp.apply(state_of(
        {{"lights", {{{"id", "spot"}, {"intensity", intensity}, {"color", {0.0, 1.0, 0.0}}}}}},
        dcp));
    const auto table = materialized(dcp);
    EXPECT_TRUE(all_finite_nonnegative(table));
    EXPECT_TRUE(all_finite_nonnegative(dcp.snapshot().upoint_radiance()));
  }
}

TEST(Dcp, ThousandsOfRandomChangesNeverGiveNanInfOrNegative) {
  const CapturedRoom& c = captured_room();
  ilf::DcpOptions o = small_options();
  o.upoints = 128;
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), o);
  Rng rng(11, 2);
  const ilf::Snapshot first = dcp.snapshot();
  for (int i = 0; i < 2000; ++i) {
    const float u = rng.uniform();
    nlohmann::json l = {{"id", "spot"}};
    if (u < 0.4f) {
      l["position"] = {-6.9 + 13.8 * rng.uniform(), 0.01 + 5.98 * rng.uniform(),
                       -6.9 + 13.8 * rng.uniform()};
      l["direction"] = {rng.uniform() - 0.5, rng.uniform() - 0.5 - 0.01, rng.uniform() - 0.5};
    } else if (u < 0.8f) {
      l["intensity"] = std::pow(10.0, -3.0 + 9.0 * rng.uniform());
      l["color"] = {rng.uniform() < 0.2f ? 0.0f : rng.uniform(), rng.uniform(), rng.uniform()};
    } else {
      l["on"] = rng.uniform() < 0.5f;
    }
    dcp.apply(state_of({{"lights", {l}}}, dcp));
    ASSERT_TRUE(all_finite_nonnegative(dcp.snapshot().upoint_radiance())) << "change " << i;
  }
  const ilf::Snapshot last = dcp.snapshot();
  for (std::size_t e = 0; e < c.ilf->table.size(); e += 7) {
    const Rgb v = last.entry(e);
    ASSERT_TRUE(is_finite(v) && v.r >= 0.0f && v.g >= 0.0f && v.b >= 0.0f) << "entry " << e;
  }
  // Snapshots are immutable: the first one still reads the captured table.
  EXPECT_LT(max_relative_difference(measured(first.materialize().table, *c.ilf),
                                    measured(c.ilf->table, *c.ilf)),
            1e-5f);
}

TEST(Dcp, AddedLightAppearsAndRemovingItRestores) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const std::vector<Rgb> original(dcp.snapshot().upoint_radiance().begin(),
                                  dcp.snapshot().upoint_radiance().end());
  const ilf::DcpResult add = dcp.add_light(test::point_light("bulb", Vec3(3, 3, -3), 20.0f, 0.05f));
  EXPECT_EQ(add.lights_added, 1u);
  EXPECT_EQ(dcp.lights().size(), 2u);
  double before = 0.0, after = 0.0;
  for (std::size_t k = 0; k < original.size(); ++k) {
    before += luminance(original[k]);
    after += luminance(dcp.snapshot().upoint_radiance()[k]);
  }
  EXPECT_GT(after, 1.5 * before);  // a bare 20 W/sr bulb outshines the 30° spot's bounce
  EXPECT_THROW(dcp.add_light(test::point_light("bulb", Vec3(0, 3, 0), 1.0f, 0.05f)), ilf::DcpError);
  dcp.remove_light("bulb");
  EXPECT_LT(max_relative_difference(dcp.snapshot().upoint_radiance(), original), 1e-6f);
  EXPECT_THROW(dcp.remove_light("bulb"), ilf::DcpError);
}

// The lights DCP holds responses for only grow: an addition costs one light's rays, a removal
// none, and the snapshot of either set of lights is exact whichever set the DCP holds (a past
// version predicted after a later addition does not see the new light).
TEST(Dcp, AdditionsCostOneResponseRemovalsNoneAndEitherSetPredictsExactly) {
  const CapturedRoom& c = captured_room();
  ilf::Dcp dcp(c.ilf, c.room, current_light_state(c.room), small_options());
  const Scene at_capture = dcp.lights_scene();
  const std::vector<Rgb> original = materialized(dcp);
  LightChange add{"bulb"};
  add.added = test::point_light("bulb", Vec3(3, 3, -3), 20.0f, 0.05f);
  const ilf::DcpResult added = dcp.apply(LightState{{add}});
  EXPECT_EQ(added.lights_added, 1u);
  EXPECT_EQ(added.lights_unchanged, 1u);
  EXPECT_EQ(added.lights_moved + added.lights_rescaled, 0u);
  EXPECT_GT(added.rays, 0u);
  const Scene with_bulb = dcp.lights_scene();
  const std::vector<Rgb> lit = materialized(dcp);
  EXPECT_GT(max_relative_difference(lit, original), 0.1f);
  EXPECT_EQ(dcp.predict_lights(at_capture).materialize().table, original);
  EXPECT_EQ(dcp.predict_lights(at_capture).lights().size(), 1u);

  LightChange remove{"bulb"};
  remove.removed = true;
  const ilf::DcpResult removed = dcp.apply(LightState{{remove}});
  EXPECT_EQ(removed.lights_removed, 1u);
  EXPECT_EQ(removed.rays, 0u);
  EXPECT_EQ(materialized(dcp), original);
  EXPECT_EQ(dcp.lights().size(), 1u);
  EXPECT_EQ(dcp.predict_lights(with_bulb).materialize().table, lit);
  // Present again as it was: its response is kept.
  const ilf::DcpResult again = dcp.apply_lights(with_bulb);
  EXPECT_EQ(again.lights_added, 1u);
  EXPECT_EQ(again.rays, 0u);
  EXPECT_EQ(materialized(dcp), lit);
  // Added elsewhere under the same id: a new response.
  Scene moved = with_bulb;
  moved.lights.back().position = Vec3(-3, 3, 3);
  EXPECT_GT(dcp.apply_lights(moved).rays, 0u);
  EXPECT_EQ(dcp.predict_lights(with_bulb).materialize().table, lit);
  EXPECT_EQ(dcp.predict_lights(at_capture).materialize().table, original);
  // Invalid additions change nothing.
  const std::vector<Rgb> before = materialized(dcp);
  LightChange outside{"far"};
  outside.added = test::point_light("far", Vec3(0, 50, 0), 1.0f, 0.05f);
  LightChange huge{"huge"};
  huge.added = test::point_light("huge", Vec3(0, 3, 0), 1.0f, 1e30f);
  for (const LightChange& bad : {outside, huge})
    EXPECT_THROW(dcp.apply(LightState{{bad}}), ilf::DcpError) << bad.id;
  EXPECT_EQ(materialized(dcp), before);
}

// A model stored outside the room (a coarse capture fitted simple-room's spot at y = 8.4 m, the
// ceiling at 6 m) must not make the light unchangeable: a change is judged on the fields it
// sets. Moving it is checked as before, and moving it back inside is accepted.
TEST(Dcp, AStoredPositionOutsideTheRoomDoesNotBlockChangesOfOtherFields) {
  const CapturedRoom& c = captured_room();
  auto outside = std::make_shared<ilf::Ilf>(*c.ilf);
  outside->lights.front().position.y = 8.4f;
  ilf::Dcp dcp(outside, c.room, current_light_state(c.room), small_options());
  const auto change = [&](const nlohmann::json& fields) {
    nlohmann::json light = fields;
    light["id"] = "spot";
    return state_of({{"lights", {light}}}, dcp);
  };
  for (const nlohmann::json& fields :
       {nlohmann::json{{"intensity", 0.5}}, nlohmann::json{{"on", false}},
        nlohmann::json{{"color", {1.0, 0.5, 0.5}}},
        nlohmann::json{{"direction", {0.0, -1.0, 0.2}}}}) {
    Scene next = dcp.lights_scene();
    const LightState s = change(fields);
    apply_light_state(next, s);
    EXPECT_NO_THROW(dcp.validate(next, s)) << fields.dump();
    EXPECT_NO_THROW(dcp.apply(s)) << fields.dump();
  }
  EXPECT_FLOAT_EQ(dcp.lights().front().intensity, 0.5f);
  try {
    dcp.apply(change({{"position", {0.0, 9.0, 0.0}}}));
    FAIL() << "a position sent above the ceiling was accepted";
  } catch (const ilf::DcpError& e) {
    EXPECT_EQ(e.field(), "lights[0].position");
  }
  EXPECT_NO_THROW(dcp.apply(change({{"position", {0.0, 5.5, 0.0}}})));
  EXPECT_FLOAT_EQ(dcp.lights().front().position.y, 5.5f);
}

}  // namespace
}  // namespace tilf
