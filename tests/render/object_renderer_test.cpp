// ObjectRenderer (docs/rendering.md): synthetic objects lit by an IncidentLight and light
// models, with a shadow catcher. Closed forms where there are any, else exact invariants.
#include <atomic>
#include <cstring>
#include <limits>

#include <gtest/gtest.h>
#include "test_scenes.hpp"
#include "test_support.hpp"

#include <tilf/render/frame_layers.hpp>
#include <tilf/render/object_renderer.hpp>
#include <tilf/render/renderer.hpp>

namespace tilf {
namespace {

using test::same_bits;

struct Constant final : IncidentLight {
  explicit Constant(Rgb v) : value(v) {}
  Rgb radiance(const Ray&) const override { return value; }
  Rgb value;
};

const Bounds3 kRegion{Vec3(-1.0f, 0.5f, -1.0f), Vec3(1.0f, 2.0f, 1.0f)};

Surface sphere(const std::string& name, const Vec3& c, float r, int material) {
  Surface s;
  s.name = name;
  s.is_sphere = true;
  s.sphere = {c, r};
  s.material = material;
  return s;
}

// A diffuse, a mirror and a glossy sphere inside kRegion.
ObjectSet three_balls() {
  ObjectSet set;
  set.scene.name = "balls";
  set.scene.materials = {make_lambertian(Rgb(0.7f)), make_mirror(),
                         make_plastic(Rgb(0.2f, 0.3f, 0.6f), 0.2f)};
  set.scene.material_names = {"white", "mirror", "glossy"};
  set.scene.surfaces = {sphere("diffuse", Vec3(-0.5f, 0.8f, 0), 0.25f, 0),
                        sphere("mirror", Vec3(0.1f, 0.8f, 0), 0.25f, 1),
                        sphere("glossy", Vec3(0.6f, 0.8f, 0.2f), 0.2f, 2)};
  set.catcher = {"floor"};
  return set;
}

// A floor (y = 0, the catcher) and nothing else: the region floats above it.
Scene floor_room() {
  Scene room = test::floor_scene(0.5f);
  room.name = "floor room";
  return room;
}

std::vector<Light> two_lights() {
  return {test::point_light("bulb", Vec3(0.5f, 3.0f, 0.5f), 8.0f, 0.1f),
          test::rect_light("panel", Vec3(-1.5f, 3.0f, -0.5f), Vec3(0, -1, 0), 0.6f, 6.0f)};
}

const Camera kInside =
    Camera::look_at(Vec3(0, 1.4f, 0.95f), Vec3(0, 0.7f, 0), Vec3(0, 1, 0), glm::radians(70.0f));
const Camera kOutside =
    Camera::look_at(Vec3(0, 2.5f, 4.0f), Vec3(0, 0.6f, 0), Vec3(0, 1, 0), glm::radians(40.0f));

RenderSettings small(int w, int h, std::uint64_t seed = 1) {
  RenderSettings s;
  s.width = w;
  s.height = h;
  s.seed = seed;
  return s;
}

TEST(ObjectRenderer, WhiteFurnaceDiffuseSphereShowsAlbedoTimesIncident) {
  // No room, no lights: a diffuse sphere under a constant incident light L reflects ρ·L; every
  // other pixel sees L.
  ObjectSet set;
  set.scene.materials = {make_lambertian(Rgb(0.6f, 0.4f, 0.2f))};
  set.scene.material_names = {"m"};
  set.scene.surfaces = {sphere("ball", Vec3(0, 1.2f, 0), 0.5f, 0)};
  const Constant incident(Rgb(1.5f));
  const EmbreeDevice device;
  const ObjectRenderer r(device, Scene{}, set, {}, incident, kRegion);
  for (const auto& [eye, fov] :
       {std::pair(kInside.position, 70.0f), std::pair(kOutside.position, 16.0f)}) {
    const Camera c = Camera::look_at(eye, Vec3(0, 1.2f, 0), Vec3(0, 1, 0), glm::radians(fov));
    const Image img = render_image(r, c, small(24, 16), 16);
    int object_pixels = 0, background_pixels = 0;
    for (int y = 0; y < 16; ++y) {
      for (int x = 0; x < 24; ++x) {
        // Pixels wholly on or off the sphere (jittered samples cover the whole pixel).
        const ViewKind k = r.view(c.generate(Vec2((x + 0.5f) / 24, (y + 0.5f) / 16), 1.5f));
        bool pure = true;
        for (const Vec2 corner : {Vec2(0.01f), Vec2(0.99f), Vec2(0.01f, 0.99f), Vec2(0.99f, 0.01f)})
          pure =
              pure && r.view(c.generate(Vec2((x + corner.x) / 24, (y + corner.y) / 16), 1.5f)) == k;
        if (!pure) continue;
        const Rgb v = img.at(x, y);
        if (k == ViewKind::Object) {
          ++object_pixels;
          EXPECT_NEAR(v.r, 0.9f, 1e-4f);
          EXPECT_NEAR(v.g, 0.6f, 1e-4f);
          EXPECT_NEAR(v.b, 0.3f, 1e-4f);
        } else {
          ++background_pixels;
          EXPECT_EQ(k, ViewKind::Nothing);
          EXPECT_EQ(v, Rgb(1.5f));
        }
      }
    }
    EXPECT_GT(background_pixels, 20) << eye.z;
    EXPECT_GT(object_pixels, 20) << eye.z;
  }
}

TEST(ObjectRenderer, SameSeedSameImageAndProgressiveEqualsOneShot) {
  const Constant incident(Rgb(0.3f, 0.35f, 0.4f));
  const EmbreeDevice device;
  const ObjectRenderer r(device, floor_room(), three_balls(), two_lights(), incident, kRegion);
  const RenderSettings s = small(32, 20, 7);
  const Image a = render_image(r, kOutside, s, 4);
  EXPECT_TRUE(same_bits(a, render_image(r, kOutside, s, 4)));
  EXPECT_FALSE(same_bits(a, render_image(r, kOutside, small(32, 20, 8), 4)));

  ProgressiveRender progressive(r, kOutside, s);
  progressive.add_samples(1);
  progressive.add_samples(3);
  EXPECT_EQ(progressive.samples(), 4);
  const Image twice = progressive.image();
  for (std::size_t i = 0; i < a.size(); ++i) {
    for (int c = 0; c < 3; ++c)
      ASSERT_NEAR(twice.pixels[i][c], a.pixels[i][c], 1e-5f * (1.0f + a.pixels[i][c]));
  }
}

// An incident light that would drown the image if anything asked it for light that the light
// models stand for: huge in every direction that meets an emitter (shrunk a little, so that
// rays grazing an emitter's rim, where the analytic and the Embree test may disagree, are not
// counted), constant elsewhere.
struct LightsInTheTable final : IncidentLight {
  explicit LightsInTheTable(std::vector<Light> ls) : lights(std::move(ls)) {
    for (Light& l : lights) {
      l.radius *= 0.9f;
      l.width *= 0.9f;
      l.height *= 0.9f;
    }
  }
  Rgb radiance(const Ray& ray) const override {
    for (const Light& l : lights) {
      if (std::isfinite(intersect_emitter(l, Ray{ray.origin, ray.dir}))) {
        ++asked;
        return Rgb(1e6f);
      }
    }
    return Rgb(0.25f);
  }
  std::vector<Light> lights;
  mutable std::atomic<int> asked{0};
};

TEST(ObjectRenderer, DirectLightNeverComesFromTheIncidentLight) {
  const std::vector<Light> lights = two_lights();
  const LightsInTheTable table(lights);
  const Constant plain(Rgb(0.25f));
  const EmbreeDevice device;
  const ObjectRenderer with_table(device, floor_room(), three_balls(), lights, table, kRegion);
  const ObjectRenderer with_plain(device, floor_room(), three_balls(), lights, plain, kRegion);
  for (const Camera& cam : {kInside, kOutside}) {
    const Image a = render_image(with_table, cam, small(32, 20), 8);
    EXPECT_EQ(table.asked.load(), 0);
    EXPECT_TRUE(same_bits(a, render_image(with_plain, cam, small(32, 20), 8)));
  }
}

// A diffuse ball over the floor catcher, and a point light straight above it.
ObjectSet ball_on_catcher() {
  ObjectSet set;
  set.scene.materials = {make_lambertian(Rgb(0.5f))};
  set.scene.material_names = {"m"};
  set.scene.surfaces = {sphere("ball", Vec3(0, 1.0f, 0), 0.3f, 0)};
  set.catcher = {"floor"};
  return set;
}
Light bulb_above() {
  return test::point_light("bulb", Vec3(0, 3, 0), 4.0f, 0.05f);
}

TEST(ObjectRenderer, CatcherShowsTheShadowAndIsTheRoomViewElsewhere) {
  // A point light straight above a diffuse ball over the floor catcher.
  const Constant incident(Rgb(0.2f));
  const EmbreeDevice device;
  const ObjectRenderer r(device, floor_room(), ball_on_catcher(), {bulb_above()}, incident,
                         kRegion);
  // Under the ball: the light's 4/9 W/m² at the floor (radiance 0.5/π·4/9 = 0.071) is gone.
  const Ray under{Vec3(0.9f, 0.6f, 0), glm::normalize(Vec3(-0.9f, -0.6f, 0))};
  ASSERT_EQ(r.view(under), ViewKind::Catcher);
  double sum = 0.0;
  const int n = 400;
  for (int i = 0; i < n; ++i) {
    Rng rng(5, static_cast<std::uint64_t>(i));
    sum += r.radiance(under, rng).g;
  }
  EXPECT_NEAR(r.room_view(under).g, 0.2f, 1e-6f);
  EXPECT_LT(sum / n, 0.2 - 0.5 * 0.071);
  // Far from the ball, almost no path meets it: those pixels are the room view bit for bit.
  const Ray far{Vec3(0.9f, 1.9f, 0.9f), glm::normalize(Vec3(3.0f, -1.9f, 3.0f))};
  ASSERT_EQ(r.view(far), ViewKind::Catcher);
  int exact = 0;
  for (int i = 0; i < 100; ++i) {
    Rng rng(9, static_cast<std::uint64_t>(i));
    exact += r.radiance(far, rng) == r.room_view(far) ? 1 : 0;
  }
  EXPECT_GT(exact, 90);
}

// Whether every corner and the centre of pixel (x, y) see the same kind (that kind), or not.
std::optional<ViewKind> pure_view(const ObjectRenderer& r, const Camera& c, int x, int y, int w,
                                  int h) {
  const float aspect = static_cast<float>(w) / static_cast<float>(h);
  const ViewKind k = r.view(c.generate(Vec2((x + 0.5f) / w, (y + 0.5f) / h), aspect));
  for (const Vec2 corner : {Vec2(0.01f), Vec2(0.99f), Vec2(0.01f, 0.99f), Vec2(0.99f, 0.01f)})
    if (r.view(c.generate(Vec2((x + corner.x) / w, (y + corner.y) / h), aspect)) != k)
      return std::nullopt;
  return k;
}

TEST(ObjectRenderer, LayersAlphaCoversTheObjectsAndTheMatteShowsTheirShadow) {
  // A point light straight above a diffuse ball over the floor catcher, seen from above.
  const Constant incident(Rgb(0.2f));
  const EmbreeDevice device;
  const ObjectRenderer r(device, floor_room(), ball_on_catcher(), {bulb_above()}, incident,
                         kRegion);
  const Camera cam =
      Camera::look_at(Vec3(0, 2.4f, 2.2f), Vec3(0, 0.4f, 0), Vec3(0, 1, 0), glm::radians(40.0f));
  const int w = 32, h = 18;
  ProgressiveLayers film(r, cam, small(w, h));
  film.add_samples(4);
  const FrameLayers l = film.layers();
  int objects = 0, others = 0, under = 0, far = 0, far_exact = 0;
  double under_matte = 0.0, direct = 0.0, indirect = 0.0;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * w + x;
      for (int c = 0; c < 3; ++c) {
        ASSERT_TRUE(std::isfinite(l.matte.pixels[i][c]));
        EXPECT_NEAR(l.direct.pixels[i][c] + l.indirect.pixels[i][c], l.objects.pixels[i][c], 1e-6f);
      }
      const auto kind = pure_view(r, cam, x, y, w, h);
      if (!kind) continue;
      if (*kind == ViewKind::Object) {
        ++objects;
        EXPECT_EQ(l.alpha[i], 1.0f);
        direct += l.direct.pixels[i].g;
        indirect += l.indirect.pixels[i].g;
        continue;
      }
      ++others;
      EXPECT_EQ(l.alpha[i], 0.0f);
      EXPECT_EQ(l.objects.pixels[i], Rgb(0.0f));
      if (*kind != ViewKind::Catcher) continue;
      const Ray ray = cam.generate(Vec2((x + 0.5f) / w, (y + 0.5f) / h), float(w) / h);
      const Vec3 p = ray.origin - (ray.origin.y / ray.dir.y) * ray.dir;  // on the floor y = 0
      const float d = glm::length(Vec2(p.x, p.z));
      if (d < 0.25f) {
        ++under;
        under_matte += l.matte.pixels[i].g;
      } else if (d > 1.5f) {
        ++far;
        far_exact += l.matte.pixels[i] == Rgb(1.0f) ? 1 : 0;
      }
    }
  }
  EXPECT_GT(objects, 10);
  EXPECT_GT(others, 100);
  EXPECT_GT(direct, 0.1 * indirect);  // the bulb lights the ball's top, the sky all of it
  EXPECT_GT(indirect, 0.1 * direct);
  ASSERT_GT(under, 0);
  // The catcher alone: 0.5 · 0.2 from the sky + 0.071 from the bulb; under the ball the bulb's
  // part is gone and the ball hides some of the sky.
  EXPECT_LT(under_matte / under, 0.75);
  ASSERT_GT(far, 20);
  EXPECT_GE(far_exact, far * 9 / 10);  // paths that never meet the ball: exactly 1
}

TEST(ObjectRenderer, LayersCompositedOverTheRoomViewAreTheFrame) {
  const Constant incident(Rgb(0.3f, 0.35f, 0.4f));
  const EmbreeDevice device;
  const ObjectRenderer r(device, floor_room(), three_balls(), two_lights(), incident, kRegion);
  // The ILF's own view of the room: the same room and lights without objects.
  const ObjectRenderer room(device, floor_room(), ObjectSet{}, two_lights(), incident, kRegion);
  for (const int spp : {1, 3}) {
    const RenderSettings s = small(32, 18, 3);
    ProgressiveLayers film(r, kOutside, s);
    film.add_samples(spp);
    const FrameLayers l = film.layers();
    EXPECT_TRUE(same_bits(l.frame, render_image(r, kOutside, s, spp)));
    const Image c = composite_over(l, render_image(room, kOutside, s, spp));
    // With one sample, every pixel; with more, those the objects cover wholly or not at all
    // (at an edge, the samples behind an object are not in the frame).
    int exact = 0, mixed = 0;
    for (std::size_t i = 0; i < c.size(); ++i) {
      if (l.alpha[i] > 0.0f && l.alpha[i] < 1.0f) {
        ++mixed;
        continue;
      }
      ++exact;
      for (int k = 0; k < 3; ++k)
        ASSERT_NEAR(c.pixels[i][k], l.frame.pixels[i][k], 1e-5f * (1.0f + l.frame.pixels[i][k]))
            << "pixel " << i << " at " << spp << " spp";
    }
    EXPECT_EQ(mixed == 0, spp == 1);
    EXPECT_GT(exact, 500);
  }
  EXPECT_THROW(composite_over(ProgressiveLayers(r, kOutside, small(8, 4)).layers(), Image(4, 8)),
               std::invalid_argument);
}

TEST(ObjectRenderer, CamerasOutsideTheRegionSeeTheRoomThroughIt) {
  // The incident light reports where it was asked from: its origin's height as red, its
  // direction as green/blue.
  struct Where final : IncidentLight {
    Rgb radiance(const Ray& ray) const override {
      return Rgb(ray.origin.y, 0.5f + 0.5f * ray.dir.y, 0.5f + 0.5f * ray.dir.z);
    }
  };
  Scene room = floor_room();
  Surface wall = test::quad_surface("wall", 20.0f, 0.0f, 0);
  for (Vec3& p : wall.mesh.positions)
    p = Vec3(p.x, p.z + 10.0f, -5.0f);  // a wall at z = -5 facing +z
  room.surfaces.push_back(wall);
  ObjectSet set = three_balls();
  const Where where;
  const EmbreeDevice device;
  const ObjectRenderer r(device, room, set, {}, where, kRegion);
  // Through the region: the lookup is along the camera ray itself, from where it enters.
  const Ray through{Vec3(-0.9f, 1.0f, 4.0f), Vec3(0, 0, -1)};
  ASSERT_EQ(r.view(through), ViewKind::Room);
  const Rgb a = r.room_view(through);
  EXPECT_NEAR(a.r, 1.0f, 1e-5f);
  EXPECT_NEAR(a.b, 0.0f, 1e-5f);
  // Over the region to the wall: the wall point seen from the region's centre.
  const Ray over{Vec3(0, 3.0f, 4.0f), Vec3(0, 0, -1)};
  ASSERT_EQ(r.view(over), ViewKind::Room);
  const Rgb b = r.room_view(over);
  const Vec3 d = glm::normalize(Vec3(0, 3.0f, -5.0f) - Vec3(0, 1.25f, 0));
  EXPECT_NEAR(b.r, 1.25f, 1e-5f);
  EXPECT_NEAR(b.g, 0.5f + 0.5f * d.y, 1e-5f);
  EXPECT_NEAR(b.b, 0.5f + 0.5f * d.z, 1e-5f);
}

TEST(ObjectRenderer, LightStoredOnSurfacesIsReadAlongTheCameraRayItself) {
  // An incident light that answers anywhere (a surface atlas) is asked along the camera ray,
  // from the camera, even where the ray never passes through the region.
  struct Anywhere final : IncidentLight {
    Rgb radiance(const Ray& ray) const override {
      return Rgb(ray.origin.y, 0.5f + 0.5f * ray.dir.y, 0.5f + 0.5f * ray.dir.z);
    }
    bool answers_anywhere() const override { return true; }
  };
  Scene room = floor_room();
  Surface wall = test::quad_surface("wall", 20.0f, 0.0f, 0);
  for (Vec3& p : wall.mesh.positions)
    p = Vec3(p.x, p.z + 10.0f, -5.0f);
  room.surfaces.push_back(wall);
  const Anywhere anywhere;
  const EmbreeDevice device;
  const ObjectRenderer r(device, room, three_balls(), {}, anywhere, kRegion);
  const Ray over{Vec3(0, 3.0f, 4.0f), Vec3(0, 0, -1)};
  ASSERT_EQ(r.view(over), ViewKind::Room);
  const Rgb b = r.room_view(over);
  EXPECT_NEAR(b.r, 3.0f, 1e-5f);
  EXPECT_NEAR(b.g, 0.5f, 1e-5f);
  EXPECT_NEAR(b.b, 0.0f, 1e-5f);
}

TEST(ObjectRenderer, NonFiniteRaysAndIncidentLightGiveFiniteZeros) {
  struct Broken final : IncidentLight {
    Rgb radiance(const Ray&) const override { return Rgb(std::numeric_limits<float>::quiet_NaN()); }
  };
  const Broken broken;
  const EmbreeDevice device;
  const ObjectRenderer r(device, floor_room(), three_balls(), two_lights(), broken, kRegion);
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  RayCounts counts;
  for (const Ray& ray : {Ray{Vec3(nan, 1, 1), Vec3(0, 0, -1)}, Ray{Vec3(0, 1, 1), Vec3(inf, 0, 0)},
                         Ray{Vec3(0, 1.4f, 1), glm::normalize(Vec3(0, -0.2f, -1))}}) {
    Rng rng(1, 2);
    const Rgb v = r.radiance(ray, rng, &counts);
    EXPECT_TRUE(is_finite(v));
    EXPECT_GE(v.r, 0.0f);
  }
  EXPECT_EQ(counts.dropped, 3u);
  const Image img = render_image(r, kOutside, small(16, 10), 2);
  for (const Rgb& p : img.pixels)
    ASSERT_TRUE(is_finite(p));
}

TEST(ObjectRenderer, RejectsObjectsOutsideTheRegionAndUnknownCatchers) {
  const Constant incident(Rgb(1.0f));
  const EmbreeDevice device;
  ObjectSet set = three_balls();
  set.scene.surfaces[2].sphere.center.y = 0.6f;  // reaches below y = 0.5
  try {
    const ObjectRenderer r(device, floor_room(), set, {}, incident, kRegion);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects[2]");
    EXPECT_NE(e.message().find("'glossy'"), std::string::npos) << e.what();
  }
  set = three_balls();
  set.catcher = {"table"};
  try {
    const ObjectRenderer r(device, floor_room(), set, {}, incident, kRegion);
    FAIL();
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "catcher[0]");
  }
  const Bounds3 nan_region{Vec3(std::numeric_limits<float>::quiet_NaN()), Vec3(1.0f)};
  EXPECT_THROW(ObjectRenderer(device, floor_room(), three_balls(), {}, incident, nan_region),
               std::invalid_argument);
}

}  // namespace
}  // namespace tilf
