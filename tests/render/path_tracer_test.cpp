// Analytic checks of the reference path tracer. Each compares against a closed form.
#include <cmath>

#include <gtest/gtest.h>
#include "test_scenes.hpp"

#include <tilf/render/camera.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/scene_loader.hpp>

#include <cstring>
#include <memory>
#include <utility>
#include <vector>

namespace tilf {
namespace {

struct Estimate {
  glm::dvec3 mean{0.0};
  glm::dvec3 stderr_{0.0};
};

// Mean and standard error of the radiance along one ray over n independent paths.
Estimate estimate(const PathTracer& tracer, const Ray& ray, int n, std::uint64_t seed) {
  glm::dvec3 sum(0.0), sum2(0.0);
  for (int i = 0; i < n; ++i) {
    Rng rng(seed, static_cast<std::uint64_t>(i));
    const glm::dvec3 v(tracer.radiance(ray, rng));
    sum += v;
    sum2 += v * v;
  }
  Estimate e;
  e.mean = sum / double(n);
  e.stderr_ = glm::sqrt(glm::max(sum2 / double(n) - e.mean * e.mean, glm::dvec3(0.0)) / double(n));
  return e;
}

// A camera ray that hits the floor (y = 0) at x from above, at an angle.
Ray ray_to_floor(float x) {
  const Vec3 target(x, 0.0f, 0.0f);
  const Vec3 origin = target + Vec3(0.3f, 1.0f, 0.2f);
  return Ray{origin, glm::normalize(target - origin)};
}

TEST(PathTracer, PointLightOnDiffusePlaneMatchesInverseSquareCosine) {
  const float rho = 0.5f, intensity = 10.0f, h = 2.0f;
  Scene sc = test::floor_scene(rho);
  sc.lights.push_back(test::point_light("bulb", Vec3(0, h, 0), intensity, 0.01f));
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  for (const float x : {0.0f, 1.0f, 3.0f, 6.0f}) {
    const float r2 = h * h + x * x;
    const float cos_theta = h / std::sqrt(r2);
    const double expected = rho / kPi * intensity * cos_theta / r2;
    const Estimate e = estimate(tracer, ray_to_floor(x), 4000, 11);
    EXPECT_NEAR(e.mean.g, expected, 0.01 * expected) << "x = " << x;
  }
}

TEST(PathTracer, BulbTouchingTheFloorStaysFiniteAndExact) {
  // Centre 1 mm above the radius: the exact sphere irradiance I / d² still holds there.
  const float rho = 0.5f, intensity = 3.0f, radius = 0.05f, h = 0.051f;
  Scene sc = test::floor_scene(rho);
  sc.lights.push_back(test::point_light("bulb", Vec3(0, h, 0), intensity, radius));
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const Ray ray{Vec3(0.0f, 0.0005f, 0.3f), glm::normalize(Vec3(0.0f, -0.0005f, -0.3f))};
  const Estimate e = estimate(tracer, ray, 4000, 5);
  const double expected = rho / kPi * intensity / (h * h);
  ASSERT_TRUE(std::isfinite(e.mean.r));
  EXPECT_NEAR(e.mean.r, expected, 0.02 * expected);
}

TEST(PathTracer, SpotFlushWithTheCeilingLightsTheFloorExactly) {
  // A spot's disc in the plane of a black ceiling (the two coincide over the disc): the floor
  // below still gets a disc's on-axis irradiance, I / (d² + r²).
  const float rho = 0.5f, intensity = 20.0f, radius = 0.1f, h = 3.0f;
  Scene sc = test::floor_scene(rho);
  sc.materials.push_back(make_lambertian(Rgb(0.0f)));
  sc.material_names.push_back("black");
  sc.surfaces.push_back(test::quad_surface("ceiling", 200.0f, h, 1));
  Light spot;
  spot.id = "spot";
  spot.type = LightType::Spot;
  spot.position = Vec3(0.0f, h, 0.0f);
  spot.direction = Vec3(0.0f, -1.0f, 0.0f);
  spot.emission = Rgb(intensity);
  spot.radius = radius;
  spot.cone_angle = glm::radians(120.0f);
  sc.lights.push_back(spot);
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  const Estimate e = estimate(tracer, ray_to_floor(0.0f), 4000, 9);
  const double expected = rho / kPi * intensity / (h * h + radius * radius);
  ASSERT_TRUE(std::isfinite(e.mean.r));
  EXPECT_NEAR(e.mean.r, expected, 0.02 * expected);
  // Looking up at the disc and just beside it: finite whichever coincident surface is reported.
  for (const float x : {0.0f, 0.05f, 0.099f, 0.101f}) {
    const Estimate up = estimate(tracer, Ray{Vec3(x, 1.0f, 0.0f), Vec3(0.0f, 1.0f, 0.0f)}, 64, 3);
    EXPECT_TRUE(std::isfinite(up.mean.r) && up.mean.r >= 0.0) << x;
  }
}

TEST(PathTracer, WhiteFurnaceClosedDiffuseEnclosure) {
  // Every wall emits Le and reflects rho: radiance is Le / (1 - rho) everywhere inside.
  for (const float rho : {0.3f, 0.5f, 0.8f}) {
    Scene sc;
    sc.materials.push_back(make_emissive(make_lambertian(Rgb(rho)), Rgb(1.0f)));
    sc.material_names.push_back("glow");
    Surface box;
    box.name = "box";
    box.mesh = make_box(Vec3(-1), Vec3(1), true);
    sc.surfaces.push_back(box);
    const EmbreeDevice device;
    const RenderScene rs(device, sc);
    const BlackIncidentLight black;
    PathTracerOptions opt;
    opt.max_depth = 1000;
    const PathTracer tracer(rs, black, opt);
    const Estimate e = estimate(
        tracer, Ray{Vec3(0.1f, 0.2f, 0.3f), glm::normalize(Vec3(1, 0.5f, 0.2f))}, 20000, 3);
    const double expected = 1.0 / (1.0 - rho);
    EXPECT_NEAR(e.mean.g, expected, 4.0 * e.stderr_.g + 1e-3) << "rho = " << rho;
    EXPECT_LT(e.stderr_.g, 0.01 * expected);
  }
}

// A glossy floor under a 1 m² area light: every strategy must converge to the same value.
TEST(PathTracer, NeeBsdfAndMisAgreeWithinNoise) {
  for (const char* kind : {"lambertian", "plastic", "conductor"}) {
    Scene sc;
    const std::string k = kind;
    sc.materials.push_back(k == "lambertian" ? make_lambertian(Rgb(0.6f))
                           : k == "plastic"  ? make_plastic(Rgb(0.4f, 0.3f, 0.2f), 0.3f)
                                             : make_conductor(Rgb(0.9f, 0.7f, 0.4f), 0.4f));
    sc.material_names.push_back(k);
    sc.surfaces.push_back(test::quad_surface("floor", 20.0f, 0.0f, 0));
    sc.lights.push_back(
        test::rect_light("panel", Vec3(0.5f, 1.5f, 0.0f), Vec3(0, -1, 0), 1.0f, 5.0f));
    const EmbreeDevice device;
    const RenderScene rs(device, sc);
    const BlackIncidentLight black;
    const Ray ray{Vec3(-1.0f, 1.0f, 0.0f), glm::normalize(Vec3(1.0f, -1.0f, 0.0f))};
    Estimate e[3];
    const LightStrategy strategies[3] = {LightStrategy::Mis, LightStrategy::NeeOnly,
                                         LightStrategy::BsdfOnly};
    for (int s = 0; s < 3; ++s) {
      PathTracerOptions opt;
      opt.strategy = strategies[s];
      const PathTracer tracer(rs, black, opt);
      e[s] = estimate(tracer, ray, 60000, 100 + s);
    }
    for (int a = 0; a < 3; ++a) {
      for (int b = a + 1; b < 3; ++b) {
        const double tol =
            4.5 * std::sqrt(e[a].stderr_.r * e[a].stderr_.r + e[b].stderr_.r * e[b].stderr_.r);
        EXPECT_NEAR(e[a].mean.r, e[b].mean.r, tol) << kind << ": strategies " << a << " vs " << b;
      }
    }
    EXPECT_GT(e[0].mean.r, 0.01) << kind;
    // MIS is never much noisier than the better of the two.
    EXPECT_LT(e[0].stderr_.r, 1.5 * std::min(e[1].stderr_.r, e[2].stderr_.r)) << kind;
  }
}

TEST(PathTracer, MirrorShowsTheLightExactly) {
  Scene sc;
  sc.materials.push_back(make_mirror(Rgb(0.8f)));
  sc.material_names.push_back("mirror");
  sc.surfaces.push_back(test::quad_surface("floor", 20.0f, 0.0f, 0));
  sc.lights.push_back(
      test::rect_light("panel", Vec3(1.0f, 1.0f, 0.0f), Vec3(0, -1, 0), 0.5f, 5.0f));
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  // Reflected off (0.5, 0, 0) towards (1, 1, 0): inside the panel.
  const Estimate hit =
      estimate(tracer, Ray{Vec3(0, 1, 0), glm::normalize(Vec3(0.5f, -1, 0))}, 100, 1);
  EXPECT_NEAR(hit.mean.g, 0.8 * 5.0, 1e-4);
  const Estimate miss =
      estimate(tracer, Ray{Vec3(0, 1, 0), glm::normalize(Vec3(-0.5f, -1, 0))}, 100, 1);
  EXPECT_EQ(miss.mean.g, 0.0);
}

TEST(PathTracer, ZeroHugeAndSwitchedOffLightsNeverGiveNaN) {
  for (const float intensity : {0.0f, 1e-30f, 1e20f, 3e38f}) {
    for (const bool on : {true, false}) {
      Scene sc = test::floor_scene(0.5f);
      Light l = test::point_light("bulb", Vec3(0, 1, 0), intensity, 0.01f);
      l.on = on;
      sc.lights.push_back(l);
      const EmbreeDevice device;
      const RenderScene rs(device, sc);
      const BlackIncidentLight black;
      const PathTracer tracer(rs, black);
      RayCounts counts;
      for (int i = 0; i < 200; ++i) {
        Rng rng(9, i);
        const Rgb v = tracer.radiance(ray_to_floor(0.5f), rng, &counts);
        ASSERT_TRUE(is_finite(v)) << intensity;
        ASSERT_GE(v.r, 0.0f);
        if (!on || intensity == 0.0f) {
          ASSERT_EQ(v, Rgb(0.0f));
        }
      }
    }
  }
}

TEST(PathTracer, EscapingRaysTakeTheIncidentLight) {
  struct Sky final : IncidentLight {
    Rgb radiance(const Ray& ray) const override { return ray.dir.y > 0.0f ? Rgb(2.0f) : Rgb(0.0f); }
  };
  // A diffuse floor under a uniform upper-hemisphere sky of 2: radiance rho * 2.
  const Scene sc = test::floor_scene(0.25f);
  const EmbreeDevice device;
  const RenderScene rs(device, sc);
  const Sky sky;
  const PathTracer tracer(rs, sky);
  const Estimate e = estimate(tracer, ray_to_floor(0.0f), 20000, 2);
  EXPECT_NEAR(e.mean.b, 0.5, 4 * e.stderr_.b + 1e-4);
}

// The batch form traces the camera rays as coherent Embree streams (packet kernels), then each
// path on its own: the same pixels bit for bit, the same streams left behind, the same counts.
void expect_batch_equals_scalar(const Scene& scene, const IncidentLight& incident,
                                const Camera& camera) {
  const EmbreeDevice device;
  const RenderScene rs(device, scene);
  const PathTracer tracer(rs, incident);
  const FilmRays rays(camera, 1.5f);
  std::vector<CameraSample> samples;
  for (int y = 0; y < 16; ++y) {
    for (int x = 0; x < 24; ++x) {
      for (int s = 0; s < 2; ++s) {  // 768 samples: three streams, the last one partial
        Rng rng(static_cast<std::uint64_t>(y * 24 + x), static_cast<std::uint64_t>(s));
        const Vec2 jitter = rng.uniform2();
        samples.push_back({rays(Vec2((x + jitter.x) / 24.0f, (y + jitter.y) / 16.0f)), rng});
      }
    }
  }
  std::vector<CameraSample> batch = samples;
  std::vector<Rgb> out(samples.size());
  RayCounts batch_counts, scalar_counts;
  tracer.radiance_batch(batch, out, batch_counts);
  int lit = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const Rgb v = tracer.radiance(samples[i].ray, samples[i].rng, &scalar_counts);
    ASSERT_EQ(std::memcmp(&v, &out[i], sizeof v), 0) << scene.name << ": sample " << i;
    ASSERT_EQ(samples[i].rng.next_u32(), batch[i].rng.next_u32()) << scene.name << ": " << i;
    lit += max_component(v) > 0.0f;
  }
  EXPECT_EQ(batch_counts.closest, scalar_counts.closest);
  EXPECT_EQ(batch_counts.occlusion, scalar_counts.occlusion);
  EXPECT_GT(scalar_counts.occlusion, 0u) << scene.name;
  EXPECT_GT(lit, 20) << scene.name;  // the rooms: only paths that find the spot's cone
}

TEST(PathTracer, BatchEqualsOneByOneBitForBit) {
  const BlackIncidentLight black;
  for (const char* name : {"simple-room", "glossy-room"}) {
    const Scene sc =
        load_scene(std::string(TILF_SOURCE_DIR "/deploy/scenes/") + name + "/scene.json");
    expect_batch_equals_scalar(sc, black, sc.cameras.at("main"));
  }
  // Open: rays escape to a sky.
  struct Sky final : IncidentLight {
    Rgb radiance(const Ray& ray) const override { return Rgb(std::max(ray.dir.y, 0.0f)); }
  };
  Scene open = test::floor_scene(0.5f);
  open.lights.push_back(test::point_light("bulb", Vec3(0, 2, 0), 10.0f, 0.05f));
  expect_batch_equals_scalar(
      open, Sky{}, Camera::look_at(Vec3(0, 3, 4), Vec3(0), Vec3(0, 1, 0), glm::radians(70.0f)));
}

// n paths from cam through both tracers, each pair drawn from the same stream: check(i, value
// a, value b, stream a, stream b) sees each pair until it returns false; the ray counts of both.
template <class Check>
std::pair<RayCounts, RayCounts> trace_pairs(const PathTracer& a, const PathTracer& b,
                                            const Camera& cam, int n, std::uint64_t seed,
                                            Check check) {
  RayCounts ca, cb;
  for (int i = 0; i < n; ++i) {
    Rng ra(seed, static_cast<std::uint64_t>(i)), rb(seed, static_cast<std::uint64_t>(i));
    const Ray ray = cam.generate(ra.uniform2(), 1.5f);
    rb.uniform2();
    const Rgb va = a.radiance(ray, ra, &ca), vb = b.radiance(ray, rb, &cb);
    if (!check(i, va, vb, ra, rb)) break;
  }
  return {ca, cb};
}

// The header's promise: as many draws per vertex whatever the lights. simple-room's spot with its
// cone widened (its disc unchanged, so the same emitter to hit), switched off, or beside a second,
// dark light outside the room: every path leaves its stream where it does in the room as it is.
TEST(PathTracer, ThePathsRandomNumbersDoNotDependOnTheLights) {
  const Scene room = load_scene(TILF_SOURCE_DIR "/deploy/scenes/simple-room/scene.json");
  ASSERT_EQ(room.lights.size(), 1u);
  Scene wide = room, off = room, two = room;
  wide.lights[0].cone_angle = glm::radians(150.0f);
  off.lights[0].on = false;
  two.lights.push_back(test::point_light("dark", Vec3(0, 40, 0), 0.0f, 0.1f));
  const EmbreeDevice device;
  const BlackIncidentLight black;
  const RenderScene base_scene(device, room);
  const PathTracer base(base_scene, black);
  const Camera& cam = room.cameras.at("main");
  for (const auto& named : {std::pair{"wide", &wide}, {"off", &off}, {"two", &two}}) {
    const char* const name = named.first;  // not a structured binding: clang 14 cannot capture one
    const Scene* const variant = named.second;
    const RenderScene rs(device, *variant);
    const PathTracer tracer(rs, black);
    int brighter = 0;
    const auto [cb, cv] =
        trace_pairs(base, tracer, cam, 3000, 8, [&](int i, Rgb vb, Rgb vv, Rng& rb, Rng& rv) {
          EXPECT_EQ(rb.next_u32(), rv.next_u32()) << name << ": path " << i;
          brighter += luminance(vv) > luminance(vb);
          return !::testing::Test::HasFailure();
        });
    EXPECT_EQ(cb.closest, cv.closest) << name;
    if (variant == &wide) {
      EXPECT_GT(brighter, 100);  // the wider cone lights what the narrow one did not
    }
  }
}

// How far each kind of vertex moves the path's stream, however many numbers are drawn ahead of
// its ray: six where it samples a light (three for the light, three for the BSDF), three where
// it samples none (a mirror's), none where the ray ends the path (it escapes or meets an
// emitter). Russian roulette, from a later depth than these paths reach, draws after them.
TEST(PathTracer, EachKindOfVertexMovesTheStreamByItsCount) {
  const EmbreeDevice device;
  const BlackIncidentLight black;
  const auto stream_after = [&](const MaterialPtr& floor, const Ray& ray, std::uint64_t stream) {
    Scene sc;
    sc.materials.push_back(floor);
    sc.material_names.push_back("floor");
    sc.surfaces.push_back(test::quad_surface("floor", 20.0f, 0.0f, 0));
    sc.lights.push_back(
        test::rect_light("panel", Vec3(1.0f, 1.0f, 0.0f), Vec3(0, -1, 0), 0.5f, 5.0f));
    const RenderScene rs(device, sc);
    const PathTracer tracer(rs, black);
    Rng rng(5, stream);
    tracer.radiance(ray, rng);
    return rng.next_u32();
  };
  const auto skipped = [](std::uint64_t stream, auto skip) {
    Rng rng(5, stream);
    skip(rng);
    return rng.next_u32();
  };
  const Ray up{Vec3(0, 1, 0), Vec3(0, 1, 0)},
      down{Vec3(0, 1, 0), glm::normalize(Vec3(0.5f, -1, 0))};
  for (std::uint64_t i = 0; i < 20; ++i) {  // a bounce off the floor escapes or meets the panel
    EXPECT_EQ(stream_after(make_lambertian(Rgb(0.5f)), up, i), skipped(i, [](Rng&) {})) << i;
    EXPECT_EQ(stream_after(make_mirror(Rgb(0.8f)), down, i),
              skipped(i, [](Rng& r) { r.skip<3>(); }))
        << i;
    const Ray at{Vec3(0.1f * static_cast<float>(i), 1, 0), Vec3(0, -1, 0)};
    EXPECT_EQ(stream_after(make_lambertian(Rgb(0.5f)), at, i),
              skipped(i, [](Rng& r) { r.skip<6>(); }))
        << i;
  }
}

// simple-room's Lambertians are shaded inline; wrapped in an emissive material that emits
// nothing, they go through the virtual calls: the same paths, bit for bit.
TEST(PathTracer, PlainDiffuseShadedInlineEqualsItsMaterial) {
  const Scene inline_room = load_scene(TILF_SOURCE_DIR "/deploy/scenes/simple-room/scene.json");
  Scene virtual_room = inline_room;
  for (MaterialPtr& m : virtual_room.materials) {
    ASSERT_TRUE(m->plain_diffuse().has_value());
    m = make_emissive(m, Rgb(0.0f));
    ASSERT_FALSE(m->plain_diffuse().has_value());
  }
  const EmbreeDevice device;
  const RenderScene a(device, inline_room), b(device, virtual_room);
  const BlackIncidentLight black;
  const PathTracer inline_tracer(a, black), virtual_tracer(b, black);
  const Camera& cam = inline_room.cameras.at("main");
  int lit = 0;
  const auto [ca, cb] = trace_pairs(
      inline_tracer, virtual_tracer, cam, 4000, 5, [&](int i, Rgb va, Rgb vb, Rng&, Rng&) {
        EXPECT_EQ(std::memcmp(&va, &vb, sizeof va), 0) << "path " << i;
        lit += max_component(va) > 0.0f;
        return !::testing::Test::HasFailure();
      });
  EXPECT_EQ(ca.closest, cb.closest);
  EXPECT_EQ(ca.occlusion, cb.occlusion);
  EXPECT_GT(lit, 100);
}

}  // namespace
}  // namespace tilf
