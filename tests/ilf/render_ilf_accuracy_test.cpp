// End-to-end accuracy of synthetic objects lit by the temporal ILF (DESIGN.md §6): the ILF-lit
// render of a diffuse sphere, a mirror sphere and a glossy torus (the room's bundled
// objects.json) against a full path trace of the room with the objects in it, at the captured
// light state and after a move, a dim and a colour change propagated by DCP. Metrics over the
// object pixels beside the noise floor (two references of different seeds). Label "accuracy":
// Release only.
#include <gtest/gtest.h>
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/renderer.hpp>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <memory>
#include <optional>

#include "probe_fixture.hpp"

namespace tilf {
namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const std::filesystem::path kScenes = std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes";

struct Setup {
  std::string name;  // bundled room
  std::array<int, 3> grid;
  int width, height, spp;
};

// One room with its objects, captured once under its declared light state.
struct Lab {
  EmbreeDevice device;
  Setup setup;
  Scene room;
  ObjectSet objects;
  Camera camera;
  std::shared_ptr<const ilf::Ilf> capture;
  std::unique_ptr<ilf::Dcp> dcp;

  explicit Lab(Setup s)
      : setup(std::move(s)),
        room(load_scene(kScenes / setup.name / "scene.json")),
        objects(load_objects(kScenes / setup.name / "objects.json")),
        camera(objects.scene.cameras.at("closeup")) {
    const auto t0 = std::chrono::steady_clock::now();
    const BlackIncidentLight black;
    const RenderScene render(device, room);
    const PathTracer tracer(render, black);
    const auto probes = capture::render_probes(
        tracer, capture::probe_grid(room.capture_region, setup.grid), {64, 32, 64, 1});
    ilf::BuildOptions o;
    // The scene's own lights as the models: a few low-resolution probes cannot triangulate a
    // 10 cm spot (SLF is judged in slf_test.cpp); this judges the renderer and DCP.
    capture = std::make_shared<const ilf::Ilf>(ilf::build_ilf(probes, room, room.lights, o));
    std::printf("%s: captured %zu probes and built the ILF in %.1f s\n", setup.name.c_str(),
                probes.size(), seconds_since(t0));
  }

  RenderSettings settings(std::uint64_t seed) const {
    RenderSettings s;
    s.width = setup.width;
    s.height = setup.height;
    s.seed = seed;
    return s;
  }

  // The room with the objects in it, path-traced at the state (what `tilf render ref` does).
  Image reference(const LightState& state, const Camera& cam, const RenderSettings& s,
                  int spp) const {
    Scene lit = room;
    apply_light_state(lit, state);
    const RenderScene rs(device, with_objects(std::move(lit), objects));
    const BlackIncidentLight black;
    return render_image(PathTracer(rs, black), cam, s, spp);
  }

  // Every light's full state after a change to the declared state (so that changes do not
  // accumulate in the DCP across tests).
  LightState full_state(const std::optional<LightState>& change) const {
    Scene s = room;
    if (change) apply_light_state(s, *change);
    return current_light_state(s);
  }

  // The ILF-lit render: the capture itself, or DCP's snapshot at the state.
  std::unique_ptr<ilf::IlfObjectRenderer> lit(const std::optional<LightState>& change) {
    if (!change) return std::make_unique<ilf::IlfObjectRenderer>(device, room, objects, capture);
    if (!dcp) {
      // Built on first use: each test runs in its own process under CTest, and the captured
      // state needs none.
      const auto t0 = std::chrono::steady_clock::now();
      ilf::DcpOptions d;
      d.upoints = 2048;
      dcp = std::make_unique<ilf::Dcp>(capture, room, current_light_state(room), d);
      std::printf("%s: DCP precomputed in %.1f s\n", setup.name.c_str(), seconds_since(t0));
    }
    dcp->apply(full_state(change));
    return std::make_unique<ilf::IlfObjectRenderer>(device, room, objects, dcp->snapshot());
  }
};

// Traces a camera ray through mirror bounces; the ray that leaves the last one.
Ray through_mirrors(const RenderScene& local, Ray ray) {
  for (int bounce = 0; bounce < 4; ++bounce) {
    const auto hit = local.intersect(ray);
    if (!hit || hit->material == nullptr || !hit->material->is_delta()) return ray;
    Vec3 n = hit->ns;
    if (glm::dot(n, ray.dir) > 0.0f) n = -n;
    const Vec3 r = glm::reflect(ray.dir, n);
    ray = Ray{hit->p + 1e-4f * n, r};
  }
  return ray;
}

float angle_between(const Vec3& a, const Vec3& b) {
  return std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0f, 1.0f));
}

// Per pixel: the object whose surface every sample of the pixel sees (-1: background, an edge
// between two things, or a mirror reflection of a light: its direct light comes from the light
// models exactly, and one sub-pixel highlight would swamp every metric, as for the probes).
std::vector<int> object_mask(const ObjectRenderer& r, const std::vector<Light>& lights,
                             const Camera& cam, int w, int h, int* highlights = nullptr) {
  std::vector<int> mask(static_cast<std::size_t>(w) * h, -1);
  const float aspect = static_cast<float>(w) / h;
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      int seen = -2;
      std::vector<Ray> out;
      for (int sy = 0; sy < 3; ++sy) {
        for (int sx = 0; sx < 3; ++sx) {
          const Vec2 f(0.02f + 0.48f * sx, 0.02f + 0.48f * sy);
          const Ray ray = cam.generate(Vec2((x + f.x) / w, (y + f.y) / h), aspect);
          const auto hit = r.local_scene().intersect(ray);
          const int s = r.view(ray) == ViewKind::Object && hit ? hit->surface : -1;
          seen = seen == -2 || seen == s ? s : -1;
          out.push_back(through_mirrors(r.local_scene(), ray));
        }
      }
      // The reflected rays' spread is the pixel's footprint in direction.
      float footprint = 0.0f;
      for (const Ray& a : out)
        footprint = std::max(footprint, angle_between(a.dir, out[4].dir));
      bool highlight = false;
      for (const Light& l : lights) {
        const float size =
            l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
        for (const Ray& a : out) {
          const Vec3 to = l.position - a.origin;
          const float angular = std::asin(std::min(1.0f, size / glm::length(to)));
          highlight = highlight || angle_between(a.dir, to) < angular + footprint;
        }
      }
      if (highlight && seen >= 0 && highlights != nullptr) ++*highlights;
      mask[static_cast<std::size_t>(y) * w + x] = highlight ? -1 : seen;
    }
  }
  return mask;
}

ilf::ErrorMetrics compare_where(const Image& pred, const Image& gt, const std::vector<int>& mask,
                                int object = -1) {
  std::vector<Rgb> p, g;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (mask[i] < 0 || (object >= 0 && mask[i] != object)) continue;
    p.push_back(pred.pixels[i]);
    g.push_back(gt.pixels[i]);
  }
  return ilf::compare(p, g);
}

// Fireflies out: caustics through the mirror ball (diffuse → mirror → a small emitter) are
// paths that neither renderer samples well, so one sample can carry a whole pixel. A pixel is
// left out when any of the three renders (ILF-lit and both references) is further than 3× the
// object's 90th-percentile luminance from the median of the three: every render is treated
// alike, and the count left out is guarded.
int drop_fireflies(const Image& a, const Image& b, const Image& c, std::vector<int>& mask,
                   std::size_t objects) {
  int dropped = 0;
  for (std::size_t k = 0; k < objects; ++k) {
    std::vector<float> l;
    for (std::size_t i = 0; i < mask.size(); ++i)
      if (mask[i] == static_cast<int>(k)) l.push_back(luminance(b.pixels[i]));
    if (l.empty()) continue;
    const std::size_t p90 = l.size() * 9 / 10;
    std::nth_element(l.begin(), l.begin() + p90, l.end());
    const float limit = 3.0f * l[p90];
    for (std::size_t i = 0; i < mask.size(); ++i) {
      if (mask[i] != static_cast<int>(k)) continue;
      std::array<float, 3> y{luminance(a.pixels[i]), luminance(b.pixels[i]),
                             luminance(c.pixels[i])};
      std::sort(y.begin(), y.end());
      if (y[1] - y[0] > limit || y[2] - y[1] > limit) {
        mask[i] = -1;
        ++dropped;
      }
    }
  }
  return dropped;
}

Rgb mean_where(const Image& img, const std::vector<int>& mask, int object) {
  glm::dvec3 sum(0.0);
  std::size_t n = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (mask[i] != object) continue;
    sum += glm::dvec3(img.pixels[i]);
    ++n;
  }
  return n > 0 ? Rgb(sum / double(n)) : Rgb(0.0f);
}

struct Outcome {
  ilf::ErrorMetrics lit, floor;
  std::vector<ilf::ErrorMetrics> per_object, per_object_floor;
  std::vector<float> mean_ratio;  // per object: mean luminance ILF-lit / reference (bias)
  ilf::ErrorMetrics direct_only;  // control: the light models alone, no ILF (initial state)
  std::vector<float> direct_mean_ratio;
  int fireflies = 0;  // object pixels left out
};

std::vector<Light> lights_at(const Lab& lab, const LightState& state) {
  Scene s = lab.room;
  apply_light_state(s, state);
  return s.lights;
}

// The catcher, for the record (not guarded: it shows the capture's blur of the pool of light,
// which is the ILF's, not the renderer's): differential rendering as rendered, and the
// simulated catcher (objects + catcher, the room's material) beside it.
void report_catcher(const Lab& lab, const ObjectRenderer& r, const Image& image, const Image& truth,
                    const Image& second) {
  std::vector<int> catcher(image.pixels.size(), -1);
  const float aspect = static_cast<float>(lab.setup.width) / lab.setup.height;
  for (int y = 0; y < lab.setup.height; ++y) {
    for (int x = 0; x < lab.setup.width; ++x) {
      bool all = true;
      for (const Vec2 f : {Vec2(0.02f), Vec2(0.98f), Vec2(0.02f, 0.98f), Vec2(0.98f, 0.02f)}) {
        const Ray ray = lab.camera.generate(
            Vec2((x + f.x) / lab.setup.width, (y + f.y) / lab.setup.height), aspect);
        all = all && r.view(ray) == ViewKind::Catcher;
      }
      if (all) catcher[static_cast<std::size_t>(y) * lab.setup.width + x] = 0;
    }
  }
  ObjectRenderOptions plain;
  plain.differential = false;
  const ObjectRenderer simulated(lab.device, lab.room, lab.objects, lab.capture->lights,
                                 *lab.capture, lab.capture->layout.region, plain);
  const auto d = compare_where(image, truth, catcher);
  const auto m = compare_where(render_image(simulated, lab.camera, lab.settings(11), lab.setup.spp),
                               truth, catcher);
  const auto f = compare_where(second, truth, catcher);
  std::printf(
      "    catcher %zu px: differential NRMSE %.4f MAPE %.2f%% | simulated NRMSE %.4f "
      "MAPE %.2f%% | floor NRMSE %.4f MAPE %.2f%%\n",
      d.count, d.nrmse_luma, d.mape, m.nrmse_luma, m.mape, f.nrmse_luma, f.mape);
}

// Control: the objects with the light models only (the ILF's light left out), to show what
// the ILF contributes.
void control(const Lab& lab, const Image& truth, const std::vector<int>& mask, Outcome& o) {
  const BlackIncidentLight black;
  const ObjectRenderer direct(lab.device, lab.room, lab.objects, lab.capture->lights, black,
                              lab.capture->layout.region);
  const Image dark = render_image(direct, lab.camera, lab.settings(11), lab.setup.spp);
  o.direct_only = compare_where(dark, truth, mask);
  std::printf("    control, light models only (no ILF): NRMSE %.4f MAPE %.2f%%, mean/reference",
              o.direct_only.nrmse_luma, o.direct_only.mape);
  for (std::size_t k = 0; k < lab.objects.scene.surfaces.size(); ++k) {
    o.direct_mean_ratio.push_back(luminance(mean_where(dark, mask, static_cast<int>(k))) /
                                  luminance(mean_where(truth, mask, static_cast<int>(k))));
    std::printf(" %.3f", o.direct_mean_ratio.back());
  }
  std::printf("\n");
}

Outcome judge(Lab& lab, const std::string& what, const std::optional<LightState>& change) {
  const auto t0 = std::chrono::steady_clock::now();
  const LightState state = lab.full_state(change);
  const auto lit = lab.lit(change);
  const Image image = render_image(lit->renderer(), lab.camera, lab.settings(11), lab.setup.spp);
  const double t_lit = seconds_since(t0);
  const Image truth = lab.reference(state, lab.camera, lab.settings(1), lab.setup.spp);
  const Image second = lab.reference(state, lab.camera, lab.settings(2), lab.setup.spp);
  int highlights = 0;
  auto mask = object_mask(lit->renderer(), lights_at(lab, state), lab.camera, lab.setup.width,
                          lab.setup.height, &highlights);
  Outcome o;
  o.fireflies = drop_fireflies(image, truth, second, mask, lab.objects.scene.surfaces.size());
  o.lit = compare_where(image, truth, mask);
  o.floor = compare_where(second, truth, mask);
  std::printf(
      "%s %-7s %zu object px (left out: %d highlight, %d firefly): ILF-lit NRMSE %.4f "
      "MAPE %.2f%% | noise floor NRMSE %.4f MAPE %.2f%% | ILF-lit render %.2f s, test "
      "%.1f s\n",
      lab.setup.name.c_str(), what.c_str(), o.lit.count, highlights, o.fireflies, o.lit.nrmse_luma,
      o.lit.mape, o.floor.nrmse_luma, o.floor.mape, t_lit, seconds_since(t0));
  for (std::size_t k = 0; k < lab.objects.scene.surfaces.size(); ++k) {
    o.per_object.push_back(compare_where(image, truth, mask, static_cast<int>(k)));
    o.per_object_floor.push_back(compare_where(second, truth, mask, static_cast<int>(k)));
    const auto& m = o.per_object.back();
    const auto& f = o.per_object_floor.back();
    o.mean_ratio.push_back(luminance(mean_where(image, mask, static_cast<int>(k))) /
                           luminance(mean_where(truth, mask, static_cast<int>(k))));
    std::printf(
        "    %-13s %4zu px: NRMSE %.4f MAPE %6.2f%% | floor NRMSE %.4f MAPE %6.2f%% | "
        "mean ILF-lit/reference %.3f\n",
        lab.objects.scene.surfaces[k].name.c_str(), m.count, m.nrmse_luma, m.mape, f.nrmse_luma,
        f.mape, o.mean_ratio.back());
  }
  if (!change) {
    report_catcher(lab, lit->renderer(), image, truth, second);
    control(lab, truth, mask, o);
  }
  return o;
}

// A close-up of the mirror ball, ILF-lit and path-traced: where the light's reflection is,
// and the ball's mean colour outside it.
struct MirrorView {
  int lit_x = 0, lit_y = 0, ref_x = 0, ref_y = 0;  // brightest pixels
  Ray lit_reflected;                               // the brightest ILF-lit pixel's reflection
  Rgb lit_mean{0.0f}, ref_mean{0.0f};              // over the ball, highlight left out
};

MirrorView mirror_closeup(Lab& lab, const std::optional<LightState>& change) {
  const Surface& ball = lab.objects.scene.surfaces[1];
  const Vec3 c = ball.sphere.center;
  const float r = ball.sphere.radius;
  const Camera cam =
      Camera::look_at(c + r * Vec3(0.0f, 1.2f, 2.8f), c, Vec3(0, 1, 0), glm::radians(45.0f));
  const int n = 48;
  RenderSettings s;
  s.width = s.height = n;
  s.seed = 5;
  const LightState state = lab.full_state(change);
  const auto lit = lab.lit(change);
  const Image image = render_image(lit->renderer(), cam, s, 2 * lab.setup.spp);
  const Image truth = lab.reference(state, cam, s, 2 * lab.setup.spp);
  const auto mask = object_mask(lit->renderer(), lights_at(lab, state), cam, n, n);
  MirrorView v;
  float best_lit = -1.0f, best_ref = -1.0f;
  for (int y = 0; y < n; ++y) {
    for (int x = 0; x < n; ++x) {
      if (lit->renderer().view(cam.generate(Vec2((x + 0.5f) / n, (y + 0.5f) / n), 1.0f)) !=
          ViewKind::Object)
        continue;
      if (luminance(image.at(x, y)) > best_lit)
        best_lit = luminance(image.at(x, y)), v.lit_x = x, v.lit_y = y;
      if (luminance(truth.at(x, y)) > best_ref)
        best_ref = luminance(truth.at(x, y)), v.ref_x = x, v.ref_y = y;
    }
  }
  v.lit_reflected =
      through_mirrors(lit->renderer().local_scene(),
                      cam.generate(Vec2((v.lit_x + 0.5f) / n, (v.lit_y + 0.5f) / n), 1.0f));
  v.lit_mean = mean_where(image, mask, 1);
  v.ref_mean = mean_where(truth, mask, 1);
  std::printf(
      "    mirror close-up: brightest pixel ILF-lit (%d, %d) %.1f, reference (%d, %d) %.1f; "
      "mean colour ILF-lit (%.4f %.4f %.4f) reference (%.4f %.4f %.4f)\n",
      v.lit_x, v.lit_y, best_lit, v.ref_x, v.ref_y, best_ref, v.lit_mean.r, v.lit_mean.g,
      v.lit_mean.b, v.ref_mean.r, v.ref_mean.g, v.ref_mean.b);
  return v;
}

LightState light_state(const Lab& lab, const std::string& id, std::optional<Vec3> position,
                       std::optional<Vec3> aim, std::optional<float> intensity,
                       std::optional<Rgb> color) {
  LightChange c;
  c.id = id;
  c.position = position;
  if (aim)
    c.direction = glm::normalize(*aim - position.value_or(lab.room.find_light(id)->position));
  c.intensity = intensity;
  c.color = color;
  return LightState{{c}};
}

// The bounds below were measured when this test was written (printed above each run) and are
// guarded with a margin: the ILF-lit render within 1.25× the noise floor on NRMSE and MAPE
// over the object pixels, and each object's mean within 5 % of the reference's (a bias that
// the noise of 100-200 pixels cannot hide).
void expect_near_floor(const Outcome& o) {
  EXPECT_GT(o.lit.count, 300u);
  EXPECT_LE(o.fireflies, static_cast<int>(o.lit.count / 33));
  EXPECT_LE(o.lit.nrmse_luma, 1.25f * o.floor.nrmse_luma);
  EXPECT_LE(o.lit.mape, 1.25f * o.floor.mape);
  for (const float r : o.mean_ratio)
    EXPECT_NEAR(r, 1.0f, 0.05f);
}

// At the captured state also: the ILF's light is what brings each object's mean to the
// reference's (the control, without it, is at least 3× further off, unless it is within 2 %).
void expect_ilf_matters(const Outcome& o) {
  expect_near_floor(o);
  for (std::size_t k = 0; k < o.mean_ratio.size(); ++k) {
    const float gap = std::abs(o.direct_mean_ratio[k] - 1.0f);
    if (gap > 0.02f) {
      EXPECT_LT(std::abs(o.mean_ratio[k] - 1.0f), gap / 3.0f) << k;
    }
  }
}

// The mirror ball in close-up shows the moved light where the reference does, in the
// direction of its new position.
void expect_mirror_shows(const MirrorView& v, const Vec3& moved, const Vec3& before) {
  EXPECT_LE(std::abs(v.lit_x - v.ref_x), 1);
  EXPECT_LE(std::abs(v.lit_y - v.ref_y), 1);
  const Vec3 o = v.lit_reflected.origin, d = v.lit_reflected.dir;
  EXPECT_LT(glm::degrees(angle_between(d, moved - o)), 5.0f);
  EXPECT_GT(glm::degrees(angle_between(d, before - o)), 15.0f);
}

// The ball's colour (what it reflects of the room) changed as in the reference.
void expect_mirror_colour(const MirrorView& v) {
  for (int c = 0; c < 3; ++c)
    EXPECT_NEAR(v.lit_mean[c] / v.ref_mean[c], 1.0f, 0.08f) << c;
  const float lit_rb = v.lit_mean.r / v.lit_mean.b, ref_rb = v.ref_mean.r / v.ref_mean.b;
  EXPECT_NEAR(lit_rb / ref_rb, 1.0f, 0.05f);
}

Lab& simple_room() {
  static Lab lab(Setup{"simple-room", {4, 2, 4}, 96, 64, 128});
  return lab;
}

TEST(RenderIlfAccuracy, SimpleRoomCapturedState) {
  expect_ilf_matters(judge(simple_room(), "initial", std::nullopt));
}

TEST(RenderIlfAccuracy, SimpleRoomMoveShowsTheMovedLightInTheMirror) {
  Lab& lab = simple_room();
  const Vec3 moved(2.0f, 5.2f, 1.5f);
  const LightState state = light_state(lab, "spot", moved, Vec3(0, 0.9f, 0), {}, {});
  expect_near_floor(judge(lab, "move", state));
  expect_mirror_shows(mirror_closeup(lab, state), moved, lab.room.find_light("spot")->position);
}

TEST(RenderIlfAccuracy, SimpleRoomDim) {
  Lab& lab = simple_room();
  expect_near_floor(judge(lab, "dim", light_state(lab, "spot", {}, {}, 0.4f, {})));
}

TEST(RenderIlfAccuracy, SimpleRoomColourBleedsIntoTheMirror) {
  Lab& lab = simple_room();
  const LightState state = light_state(lab, "spot", {}, {}, 1.0f, Rgb(1.0f, 0.6f, 0.3f));
  expect_near_floor(judge(lab, "colour", state));
  expect_mirror_colour(mirror_closeup(lab, state));
}

Lab& studio() {
  static Lab lab(Setup{"studio", {3, 2, 3}, 96, 64, 128});
  return lab;
}

TEST(RenderIlfAccuracy, StudioCapturedState) {
  expect_ilf_matters(judge(studio(), "initial", std::nullopt));
}

TEST(RenderIlfAccuracy, StudioMoveShowsTheMovedLightInTheMirror) {
  Lab& lab = studio();
  const Vec3 moved(-1.2f, 2.7f, 1.6f);
  const LightState state = light_state(lab, "spot", moved, Vec3(0, 0.9f, 0), {}, {});
  expect_near_floor(judge(lab, "move", state));
  expect_mirror_shows(mirror_closeup(lab, state), moved, lab.room.find_light("spot")->position);
}

TEST(RenderIlfAccuracy, StudioDim) {
  Lab& lab = studio();
  LightState state = light_state(lab, "panel1", {}, {}, 0.3f, {});
  state.lights.push_back(light_state(lab, "panel2", {}, {}, 0.3f, {}).lights.front());
  expect_near_floor(judge(lab, "dim", state));
}

TEST(RenderIlfAccuracy, StudioColourBleedsIntoTheMirror) {
  Lab& lab = studio();
  LightState state = light_state(lab, "panel1", {}, {}, {}, Rgb(1.0f, 0.5f, 0.2f));
  state.lights.push_back(
      light_state(lab, "panel2", {}, {}, {}, Rgb(1.0f, 0.5f, 0.2f)).lights.front());
  expect_near_floor(judge(lab, "colour", state));
  expect_mirror_colour(mirror_closeup(lab, state));
}

}  // namespace
}  // namespace tilf
