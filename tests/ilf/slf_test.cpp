// Source light fields: blob detection on drawn lat-long images, ray triangulation, extraction
// and matching on analytic probes (the acceptance on path-traced rooms: slf_accuracy_test.cpp).
#include <gtest/gtest.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/slf.hpp>
#include <tilf/render/onb.hpp>
#include <tilf/render/scene_loader.hpp>

#include <glm/gtc/matrix_transform.hpp>

#include <cmath>
#include <cstdio>
#include <random>

#include "angles.hpp"

namespace tilf::ilf {
namespace {

using test::angle_deg;

Vec3 dir_from(float theta_deg, float phi_deg) {
  return latlong_direction(Vec2(phi_deg / 360.0f, theta_deg / 180.0f));
}

// Fraction of pixel (x, y) inside the cap of angular radius rho around c, by 48 x 48 samples
// weighted by sin θ (equal-area within the pixel).
float cap_coverage(int x, int y, int w, int h, const Vec3& c, float rho) {
  const float cr = std::cos(rho);
  double in = 0.0, all = 0.0;
  constexpr int n = 48;
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      const Vec2 uv((x + (i + 0.5f) / n) / w, (y + (j + 0.5f) / n) / h);
      const float wt = std::sin(kPi * uv.y);
      all += wt;
      if (glm::dot(latlong_direction(uv), c) >= cr) in += wt;
    }
  }
  return all > 0.0 ? static_cast<float>(in / all) : 0.0f;
}

// A disk light of radiance l and angular radius rho drawn over the probe's image.
void draw_disk(Image& im, const Vec3& c, float rho, const Rgb& l) {
  for (int y = 0; y < im.height; ++y) {
    for (int x = 0; x < im.width; ++x) {
      // Cheap reject: pixel centre far from the cap.
      const Vec3 d = latlong_direction(Vec2((x + 0.5f) / im.width, (y + 0.5f) / im.height));
      if (glm::dot(d, c) < std::cos(rho + 3.0f * kPi / im.height)) continue;
      const float cov = cap_coverage(x, y, im.width, im.height, c, rho);
      im.at(x, y) = cov * l + (1.0f - cov) * im.at(x, y);
    }
  }
}

float cap_solid_angle(float rho) {
  return 2.0f * kPi * (1.0f - std::cos(rho));
}

LightProbe probe_with(int w, Rgb background) {
  LightProbe p;
  p.image = Image(w, w / 2, background);
  return p;
}

// ---------------------------------------------------------------------------------------------
// Blob detection

TEST(SlfBlobs, ResolvedDiskAtAKnownDirection) {
  LightProbe p = probe_with(128, Rgb(0.1f));
  const Vec3 c = dir_from(60.0f, 100.0f);
  const float rho = glm::radians(5.0f);
  draw_disk(p.image, c, rho, Rgb(50.0f));
  const auto blobs = detect_light_blobs(p);
  ASSERT_EQ(blobs.size(), 1u);
  const LightBlob& b = blobs[0];
  EXPECT_LT(angle_deg(b.direction, c), 0.1f);
  EXPECT_TRUE(b.resolved);
  EXPECT_NEAR(luminance(b.core_radiance), 50.0f, 2.5f);
  // The flux (L·Ω) is right whatever the pixelation: partly covered pixels lose the background.
  const float omega = cap_solid_angle(rho);
  EXPECT_NEAR(luminance(b.flux), 50.0f * omega, 0.02f * 50.0f * omega);
  EXPECT_NEAR(b.effective_solid_angle, omega, 0.06f * omega);
  EXPECT_GT(b.solid_angle, 0.8f * omega);
  EXPECT_LT(b.aspect, 1.15f);
  EXPECT_EQ(b.probe, p.id);
}

// Sub-pixel disks anywhere on the sphere: the centroid stays well inside a pixel and the flux
// is conserved (the quantities triangulation and emission rest on).
TEST(SlfBlobs, SubPixelDisksKeepDirectionAndFlux) {
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  const int w = 128;
  const float pixel = 180.0f / (w / 2);
  float worst = 0.0f, sum = 0.0f;
  const int n = 40;
  for (int i = 0; i < n; ++i) {
    LightProbe p = probe_with(w, Rgb(0.05f));
    const Vec3 c = dir_from(20.0f + 140.0f * u(rng), 360.0f * u(rng));
    const float rho = glm::radians(0.6f + 0.8f * u(rng));  // 0.4 to 1 pixel across
    draw_disk(p.image, c, rho, Rgb(2000.0f));
    const auto blobs = detect_light_blobs(p);
    ASSERT_EQ(blobs.size(), 1u) << "disk " << i;
    const float err = angle_deg(blobs[0].direction, c) / pixel;
    worst = std::max(worst, err);
    sum += err;
    const float flux = 2000.0f * cap_solid_angle(rho);
    EXPECT_NEAR(luminance(blobs[0].flux), flux, 0.03f * flux) << "disk " << i;
  }
  std::printf("sub-pixel disks: centroid error mean %.3f, max %.3f pixels\n", sum / n, worst);
  EXPECT_LT(sum / n, 0.15f);
  EXPECT_LT(worst, 0.5f);  // a disk inside one pixel says no more than that pixel
}

TEST(SlfBlobs, DiskOnTheAzimuthSeamIsOneBlob) {
  LightProbe p = probe_with(128, Rgb(0.1f));
  const Vec3 c = dir_from(90.0f, 0.0f);  // u = 0: half the disk in the last columns
  draw_disk(p.image, c, glm::radians(4.0f), Rgb(30.0f));
  const auto blobs = detect_light_blobs(p);
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_LT(angle_deg(blobs[0].direction, c), 0.1f);
  EXPECT_LT(angle_deg(c, Vec3(0, 0, -1)), 1e-3f);
}

TEST(SlfBlobs, DisksAtAndAcrossThePolesAreOneBlob) {
  for (const auto& [c, name] :
       {std::pair{Vec3(0, 1, 0), "north pole"}, std::pair{Vec3(0, -1, 0), "south pole"},
        std::pair{dir_from(2.0f, 37.0f), "straddling the north pole"},
        std::pair{dir_from(177.5f, 300.0f), "straddling the south pole"}}) {
    LightProbe p = probe_with(128, Rgb(0.1f));
    draw_disk(p.image, c, glm::radians(4.0f), Rgb(30.0f));
    const auto blobs = detect_light_blobs(p);
    ASSERT_EQ(blobs.size(), 1u) << name;
    EXPECT_LT(angle_deg(blobs[0].direction, c), 0.56f) << name;  // 0.2 px
    const float flux = 30.0f * cap_solid_angle(glm::radians(4.0f));
    EXPECT_NEAR(luminance(blobs[0].flux), flux, 0.03f * flux) << name;
  }
}

TEST(SlfBlobs, SeparateDisksBrightestFirstAndOrientationApplied) {
  LightProbe p = probe_with(128, Rgb(0.2f));
  const Vec3 a = dir_from(45.0f, 30.0f), b = dir_from(120.0f, 250.0f);
  draw_disk(p.image, a, glm::radians(3.0f), Rgb(20.0f));
  draw_disk(p.image, b, glm::radians(3.0f), Rgb(80.0f));
  // Probe frame rotated 90° about +Y: blob directions come out in the scene frame.
  p.orientation = Mat3(glm::rotate(Mat4(1.0f), 0.5f * kPi, Vec3(0, 1, 0)));
  const auto blobs = detect_light_blobs(p);
  ASSERT_EQ(blobs.size(), 2u);
  // About two pixels across and not resolved: the saturating centroid weights (which keep a
  // spot's fading edge from dragging the centroid) leave up to ~0.2 px (0.56°) here.
  EXPECT_LT(angle_deg(blobs[0].direction, p.orientation * b), 0.56f);
  EXPECT_LT(angle_deg(blobs[1].direction, p.orientation * a), 0.56f);
}

TEST(SlfBlobs, ThresholdFollowsTheProbesOwnStatistics) {
  LightProbe p = probe_with(64, Rgb(0.1f));
  draw_disk(p.image, dir_from(70.0f, 10.0f), glm::radians(6.0f), Rgb(5.0f));
  // 50 × the background: a light. Scaling the whole image (another exposure) changes nothing.
  ASSERT_EQ(detect_light_blobs(p).size(), 1u);
  for (Rgb& c : p.image.pixels)
    c *= 1000.0f;
  ASSERT_EQ(detect_light_blobs(p).size(), 1u);
  // A region only 5 × the median is a lit wall, not a light.
  LightProbe wall = probe_with(64, Rgb(0.1f));
  draw_disk(wall.image, dir_from(70.0f, 10.0f), glm::radians(20.0f), Rgb(0.5f));
  EXPECT_TRUE(detect_light_blobs(wall).empty());
  // Uniform: nothing stands out.
  EXPECT_TRUE(detect_light_blobs(probe_with(64, Rgb(3.0f))).empty());
}

TEST(SlfBlobs, NonFinitePixelsAreSkipped) {
  LightProbe p = probe_with(64, Rgb(0.1f));
  const Vec3 c = dir_from(80.0f, 200.0f);
  draw_disk(p.image, c, glm::radians(6.0f), Rgb(40.0f));
  const Vec2 uv = latlong_uv(c);
  const int cx = static_cast<int>(uv.x * 64), cy = static_cast<int>(uv.y * 32);
  p.image.at(cx, cy) = Rgb(NAN);  // inside the disk
  p.image.at(cx + 1, cy) = Rgb(INFINITY, 0.0f, 0.0f);
  for (int x = 0; x < 64; x += 3)
    p.image.at(x, 3) = Rgb(NAN);  // and scattered through the background
  const auto blobs = detect_light_blobs(p);
  ASSERT_EQ(blobs.size(), 1u);
  EXPECT_TRUE(is_finite(blobs[0].direction) && is_finite(blobs[0].flux));
  EXPECT_TRUE(std::isfinite(blobs[0].effective_solid_angle) && std::isfinite(blobs[0].aspect));
  EXPECT_LT(angle_deg(blobs[0].direction, c), 1.0f);  // 0.2 px: the holes are filled in
  LightProbe all_nan = probe_with(64, Rgb(NAN));
  EXPECT_TRUE(detect_light_blobs(all_nan).empty());
}

TEST(SlfBlobs, MalformedInputThrows) {
  LightProbe p = probe_with(64, Rgb(0.1f));
  p.image.width = 60;
  EXPECT_THROW(detect_light_blobs(p), std::invalid_argument);
  LightProbe q = probe_with(64, Rgb(0.1f));
  q.image.pixels.pop_back();
  EXPECT_THROW(detect_light_blobs(q), std::invalid_argument);
  EXPECT_THROW(detect_light_blobs(LightProbe{}), std::invalid_argument);
  SlfOptions bad;
  bad.median_factor = NAN;
  EXPECT_THROW(detect_light_blobs(probe_with(64, Rgb(0.1f)), bad), std::invalid_argument);
  bad = {};
  bad.min_blob_pixels = 0;
  EXPECT_THROW(detect_light_blobs(probe_with(64, Rgb(0.1f)), bad), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Triangulation

TEST(SlfTriangulation, ExactRaysMeetAtThePoint) {
  const Vec3 x(0.3f, 2.5f, -1.2f);
  const std::vector<Vec3> o{{0, 0, 0}, {1, 0.5f, 0}, {-1, 1, 1}, {0.5f, 0.2f, 2}, {2, 1, -2}};
  std::vector<Vec3> d;
  for (const Vec3& oi : o)
    d.push_back((x - oi) * 3.0f);  // need not be unit
  EXPECT_LT(glm::length(triangulate_rays(o, d) - x), 1e-4f);
  const auto t = try_triangulate_rays(o, d);
  ASSERT_TRUE(t.has_value());
  EXPECT_LT(t->rms, 1e-4f);
}

TEST(SlfTriangulation, NoisyRaysLandNearThePoint) {
  std::mt19937 rng(11);
  std::normal_distribution<float> noise(0.0f, glm::radians(0.3f));
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  const Vec3 x(0.0f, 3.0f, 0.0f);
  std::vector<Vec3> o, d;
  for (int i = 0; i < 30; ++i) {
    o.emplace_back(1.5f * u(rng), 1.0f + 0.3f * u(rng), 1.5f * u(rng));
    const Vec3 dir = glm::normalize(x - o.back());
    const Onb f = Onb::from_normal(dir);
    d.push_back(glm::normalize(dir + noise(rng) * f.s + noise(rng) * f.t));
  }
  const auto t = try_triangulate_rays(o, d);
  ASSERT_TRUE(t.has_value());
  const float err = glm::length(t->point - x);
  // 0.3° at ~2 m is ~1 cm per ray; the baseline of ~1.5 m at 2 m costs some depth.
  EXPECT_LT(err, 0.03f);
  EXPECT_GT(t->rms, 0.002f);
  EXPECT_LT(t->rms, 0.03f);
}

TEST(SlfTriangulation, NearlyParallelRaysAreAClearFailure) {
  const std::vector<Vec3> o{{0, 0, 0}, {0.001f, 0, 0}};
  const std::vector<Vec3> d{{0, 1, 0}, {0, 1, 0}};
  EXPECT_FALSE(try_triangulate_rays(o, d).has_value());
  try {
    triangulate_rays(o, d);
    ADD_FAILURE() << "parallel rays triangulated";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("parallel"), std::string::npos) << e.what();
  }
  // 1° apart is enough.
  const std::vector<Vec3> d2{{0, 1, 0},
                             {-std::sin(glm::radians(1.0f)), std::cos(glm::radians(1.0f)), 0}};
  const std::vector<Vec3> o2{{0, 0, 0}, {0.1f, 0, 0}};
  EXPECT_TRUE(try_triangulate_rays(o2, d2).has_value());
}

TEST(SlfTriangulation, BadInputIsRejected) {
  const std::vector<Vec3> o{{0, 0, 0}, {1, 0, 0}};
  const std::vector<Vec3> d1{{0, 1, 0}};
  EXPECT_THROW(try_triangulate_rays(o, d1), std::invalid_argument);
  EXPECT_THROW(triangulate_rays(o, d1), std::invalid_argument);
  EXPECT_THROW(triangulate_rays(std::span(o).first(1), std::span(d1)), std::invalid_argument);
  const std::vector<Vec3> dn{{0, 1, 0}, {NAN, 1, 0}};
  EXPECT_FALSE(try_triangulate_rays(o, dn).has_value());
  EXPECT_THROW(triangulate_rays(o, dn), std::invalid_argument);
  const std::vector<Vec3> dz{{0, 1, 0}, {0, 0, 0}};
  EXPECT_THROW(triangulate_rays(o, dz), std::invalid_argument);
}

// ---------------------------------------------------------------------------------------------
// Extraction and matching on analytic probes: spheres drawn by exact ray casting.

struct Sphere {
  Vec3 c;
  float r;
  float radiance;
};

LightProbe sphere_probe(int id, const Vec3& at, std::span<const Sphere> spheres, int w = 128) {
  LightProbe p;
  p.id = id;
  p.position = at;
  p.image = Image(w, w / 2, Rgb(0.05f));
  for (int y = 0; y < p.image.height; ++y) {
    for (int x = 0; x < w; ++x) {
      for (const Sphere& s : spheres) {
        const Vec3 to = s.c - at;
        const float rho = std::asin(std::min(1.0f, s.r / glm::length(to)));
        const Vec3 d = latlong_direction(Vec2((x + 0.5f) / w, (y + 0.5f) / p.image.height));
        if (glm::dot(d, glm::normalize(to)) < std::cos(rho + 3.0f * kPi / p.image.height)) continue;
        const float cov = cap_coverage(x, y, w, p.image.height, glm::normalize(to), rho);
        p.image.at(x, y) = cov * Rgb(s.radiance) + (1.0f - cov) * p.image.at(x, y);
      }
    }
  }
  return p;
}

TEST(SlfExtraction, ThreeBulbsAreFoundAndALoneBlobIsReported) {
  const std::vector<Sphere> bulbs{{{-1.0f, 2.8f, 0.5f}, 0.08f, 800.0f},
                                  {{1.2f, 2.6f, -0.4f}, 0.12f, 300.0f},
                                  {{0.2f, 2.9f, -1.5f}, 0.05f, 2000.0f}};
  std::vector<LightProbe> probes;
  int id = 0;
  for (float x : {-0.6f, 0.6f}) {
    for (float y : {1.0f, 1.5f}) {
      for (float z : {-0.5f, 0.5f}) {
        std::vector<Sphere> seen = bulbs;
        if (id == 0) seen.push_back({{2.0f, 1.0f, 2.0f}, 0.1f, 500.0f});  // only probe 0 sees it
        probes.push_back(sphere_probe(id++, {x, y, z}, seen));
      }
    }
  }
  SlfReport report;
  auto fits = extract_lights(probes, {}, &report);
  ASSERT_EQ(fits.size(), bulbs.size());
  EXPECT_FALSE(report.dropped.empty());
  EXPECT_FALSE(report.messages.empty());

  std::vector<Light> truth;
  for (std::size_t i = 0; i < bulbs.size(); ++i) {
    Light l;
    l.id = "bulb" + std::to_string(i);
    l.type = LightType::Point;
    l.position = bulbs[i].c;
    l.radius = 0.2f;  // declared wrongly on purpose: the size here is not observed
    truth.push_back(l);
  }
  match_lights(fits, truth);
  for (const FittedLight& f : fits) {
    ASSERT_FALSE(f.matched_id.empty());
    const int i = f.matched_id.back() - '0';
    const Sphere& s = bulbs[i];
    const float err = glm::length(f.model.position - s.c);
    std::printf("%s: error %.4f m, %d probes, ray rms %.4f m, intensity %.1f (true %.1f)\n",
                f.matched_id.c_str(), err, f.observations, f.ray_rms, luminance(f.model.emission),
                s.radiance * kPi * s.r * s.r);
    EXPECT_LT(err, 0.03f) << f.matched_id;  // 1.5 % of the ~2 m range
    EXPECT_EQ(f.observations, 8) << f.matched_id;
    EXPECT_EQ(f.model.type, LightType::Point);
    EXPECT_EQ(f.model.id, f.matched_id);
    EXPECT_FLOAT_EQ(f.match_distance, glm::length(f.model.position - s.c));
    // A sphere's intensity is L·π r² from every side: the flux says so even when unresolved.
    const float intensity = s.radiance * kPi * s.r * s.r;
    EXPECT_NEAR(luminance(f.model.emission), intensity, 0.05f * intensity) << f.matched_id;
    if (!f.size_observed) {
      EXPECT_FLOAT_EQ(f.model.radius, 0.2f);
    }
  }
}

TEST(SlfExtraction, RejectsEmptyAndMalformedProbeSets) {
  EXPECT_THROW(extract_lights({}), std::invalid_argument);
  std::vector<LightProbe> probes{probe_with(64, Rgb(0.1f)), probe_with(64, Rgb(0.1f))};
  probes[1].position = Vec3(NAN);
  EXPECT_THROW(extract_lights(probes), std::invalid_argument);
  probes[1].position = Vec3(1.0f);
  probes[1].image = Image(32, 32);
  EXPECT_THROW(extract_lights(probes), std::invalid_argument);
  // Dark probes: no lights, no error.
  probes[1].image = Image(64, 32, Rgb(0.1f));
  EXPECT_TRUE(extract_lights(probes).empty());
}

FittedLight fit_at(const Vec3& p, LightType type) {
  FittedLight f;
  f.model.position = p;
  f.model.type = type;
  f.model.radius = 0.3f;
  return f;
}

TEST(SlfMatching, GreedyOneToOneNearestWithDeclaredValuesForTheUnobserved) {
  std::vector<Light> scene(2);
  scene[0].id = "a";
  scene[0].type = LightType::Spot;
  scene[0].position = Vec3(0, 3, 0);
  scene[0].cone_angle = glm::radians(30.0f);
  scene[0].falloff = 0.2f;
  scene[0].radius = 0.05f;
  scene[1].id = "b";
  scene[1].type = LightType::Point;
  scene[1].position = Vec3(2, 3, 0);
  scene[1].radius = 0.07f;

  std::vector<FittedLight> fits{fit_at({0.1f, 3, 0}, LightType::Point),  // a, type unseen
                                fit_at({0.05f, 3, 0}, LightType::Spot),  // nearer to a
                                fit_at({2, 3.2f, 0}, LightType::Point),  // b
                                fit_at({9, 9, 9}, LightType::Point)};    // nothing near
  for (std::size_t i = 0; i < fits.size(); ++i)
    fits[i].model.id = "slf-" + std::to_string(i);
  fits[1].type_observed = true;
  fits[1].orientation_observed = true;
  fits[1].model.direction = Vec3(0, -1, 0);
  fits[1].model.cone_angle = glm::radians(50.0f);
  match_lights(fits, scene, 1.0f);

  EXPECT_EQ(fits[1].matched_id, "a");  // the nearest pair goes first
  EXPECT_NEAR(fits[1].match_distance, 0.05f, 1e-6f);
  EXPECT_EQ(fits[1].model.id, "a");
  EXPECT_EQ(fits[1].model.type, LightType::Spot);
  EXPECT_FLOAT_EQ(fits[1].model.cone_angle, glm::radians(30.0f));  // declared, not observable
  EXPECT_FLOAT_EQ(fits[1].model.falloff, 0.2f);
  EXPECT_FLOAT_EQ(fits[1].model.radius, 0.05f);  // size not observed

  EXPECT_EQ(fits[0].matched_id, "");  // a was taken; b is nearer to fit 2
  EXPECT_EQ(fits[0].model.id, "slf-0");
  EXPECT_EQ(fits[0].match_distance, -1.0f);
  EXPECT_EQ(fits[2].matched_id, "b");
  EXPECT_NEAR(fits[2].match_distance, 0.2f, 1e-5f);
  EXPECT_EQ(fits[2].model.type, LightType::Point);
  EXPECT_FLOAT_EQ(fits[2].model.radius, 0.07f);
  EXPECT_EQ(fits[3].matched_id, "");  // beyond max_distance
  EXPECT_EQ(fits[3].model.id, "slf-3");

  // Type not observed: the scene's type wins.
  std::vector<FittedLight> one{fit_at({0.1f, 3, 0}, LightType::Point)};
  match_lights(one, std::span(scene).first(1));
  EXPECT_EQ(one[0].model.type, LightType::Spot);
  EXPECT_EQ(one[0].model.direction, scene[0].direction);
}

// A coarse capture of simple-room (4×2×4 probes of 32×16) fits the spot at y = 8.4 m, above
// the 6 m ceiling: moved just inside, with its emission re-derived there and the move reported.
TEST(SlfConfinement, AFitOutsideTheRoomIsMovedInsideAndReported) {
  Bounds3 room;
  room.extend(Vec3(-7, 0, -7));
  room.extend(Vec3(7, 6, 7));
  std::vector<FittedLight> fits{fit_at({0.5f, 8.4f, -1}, LightType::Point),
                                fit_at({1, 5.5f, 1}, LightType::Point),
                                fit_at({3, -9, 2}, LightType::Point),     // a phantom
                                fit_at({2, 1, 7.2f}, LightType::Point)};  // a lamp on a wall
  fits[0].model.id = "spot";
  fits[0].matched_id = "spot";
  fits[2].model.id = "slf-2";
  fits[3].model.id = "slf-3";
  fits[0].model.radius = 0.1f;
  LightBlob seen;
  seen.flux = Rgb(2.0f);
  fits[0].blobs = {seen};
  fits[0].probe_positions = {Vec3(0.5f, 1.0f, -1)};
  const Light inside = fits[1].model;
  SlfReport report;
  EXPECT_EQ(confine_lights(fits, room, &report), 2u);
  ASSERT_EQ(fits.size(), 3u);  // the phantom 9 m below the floor is dropped
  EXPECT_EQ(fits[2].model.id, "slf-3");
  EXPECT_NEAR(fits[2].model.position.z, 7.0f - 0.31f, 1e-5f);  // unmatched, 0.2 m out: moved

  const Vec3 p = fits[0].model.position;
  EXPECT_TRUE(room.contains(p));
  EXPECT_NEAR(p.y, 6.0f - 0.11f, 1e-5f);  // 1 cm plus its radius below the ceiling
  EXPECT_FLOAT_EQ(p.x, 0.5f);
  EXPECT_FLOAT_EQ(p.z, -1.0f);
  EXPECT_NEAR(fits[0].moved_into_room, 8.4f - p.y, 1e-5f);
  // A point light's emission is flux · d² from the probe, at the new distance.
  EXPECT_NEAR(fits[0].model.emission.x, 2.0f * (p.y - 1.0f) * (p.y - 1.0f), 1e-3f);
  ASSERT_EQ(report.messages.size(), 3u);
  EXPECT_NE(report.messages[0].find("spot"), std::string::npos) << report.messages[0];
  EXPECT_NE(report.messages[0].find("outside the room"), std::string::npos) << report.messages[0];
  EXPECT_EQ(fits[0].notes.back(), report.messages[0]);
  EXPECT_NE(report.messages[1].find("slf-2"), std::string::npos) << report.messages[1];
  EXPECT_NE(report.messages[1].find("dropped"), std::string::npos) << report.messages[1];

  EXPECT_EQ(fits[1].model.position, inside.position);  // inside already: untouched
  EXPECT_EQ(fits[1].moved_into_room, 0.0f);
  EXPECT_TRUE(fits[1].notes.empty());
}

}  // namespace
}  // namespace tilf::ilf
