// SLF acceptance on path-traced probes of the bundled simple-room and studio: fitted light
// positions within 2 % of the room's largest dimension. Slow, so Release only (label accuracy).
#include <gtest/gtest.h>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/slf.hpp>
#include <tilf/render/scene_loader.hpp>

#include <algorithm>
#include <cstdio>

#include "angles.hpp"

namespace tilf::ilf {
namespace {

using test::angle_deg;

// ---------------------------------------------------------------------------------------------
// Acceptance on path-traced probes.

struct Capture {
  Scene scene;
  std::vector<LightProbe> probes;
};

// Only the emitters seen directly matter, so one bounce (direct light on the walls, which the
// thresholds must still reject) is enough and keeps the test fast.
Capture capture(const std::string& name, const std::array<int, 3>& grid, int width, int spp) {
  const EmbreeDevice device;
  const RenderScene rs(
      device, load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/" + name + "/scene.json"));
  const BlackIncidentLight black;
  PathTracerOptions opt;
  opt.max_depth = 1;
  const PathTracer tracer(rs, black, opt);
  Capture c;
  c.scene = rs.scene();
  const capture::ProbeSettings settings{width, width / 2, spp, 7};
  c.probes =
      capture::render_probes(tracer, capture::probe_grid(c.scene.capture_region, grid), settings);
  return c;
}

float room_size(const Scene& s) {
  const Vec3 e = s.bounds().extent();
  return std::max({e.x, e.y, e.z});
}

// Extracts, matches and checks every scene light's position error; returns the fits.
std::vector<FittedLight> check_scene(const Capture& c) {
  SlfReport report;
  std::vector<FittedLight> fits = extract_lights(c.probes, {}, &report);
  for (const std::string& m : report.messages)
    std::printf("  [%s] %s\n", c.scene.name.c_str(), m.c_str());
  match_lights(fits, c.scene.lights);
  const float size = room_size(c.scene);
  for (const FittedLight& f : fits) {
    const Light& m = f.model;
    std::printf(
        "[%s] %-6s -> %-6s type %d at (%.3f, %.3f, %.3f), %2d probes, ray rms %.3f m, match "
        "%.3f m = %.2f %% of %.0f m\n",
        c.scene.name.c_str(), m.id.c_str(), f.matched_id.c_str(), static_cast<int>(m.type),
        m.position.x, m.position.y, m.position.z, f.observations, f.ray_rms, f.match_distance,
        100.0f * f.match_distance / size, size);
    for (const std::string& n : f.notes)
      std::printf("           %s\n", n.c_str());
    EXPECT_FALSE(f.matched_id.empty()) << "spurious light " << m.id << " at (" << m.position.x
                                       << ", " << m.position.y << ", " << m.position.z << ")";
  }
  for (const Light& truth : c.scene.lights) {
    const auto it = std::find_if(fits.begin(), fits.end(),
                                 [&](const FittedLight& f) { return f.matched_id == truth.id; });
    if (it == fits.end()) {
      ADD_FAILURE() << truth.id << " not found";
      continue;
    }
    const float err = glm::length(it->model.position - truth.position);
    std::printf(
        "[%s] %s: position error %.4f m = %.2f %% of the room (%.0f m); emission %.2f "
        "(declared %.2f)\n",
        c.scene.name.c_str(), truth.id.c_str(), err, 100.0f * err / size, size,
        luminance(it->model.emission), luminance(truth.scaled_emission()));
    EXPECT_LT(err, 0.02f * size) << truth.id;
    EXPECT_EQ(it->model.type, truth.type) << truth.id;
    EXPECT_TRUE(is_finite(it->model.emission) && is_finite(it->model.direction));
  }
  return fits;
}

const FittedLight& fit_for(const std::vector<FittedLight>& fits, const std::string& id) {
  return *std::find_if(fits.begin(), fits.end(),
                       [&](const FittedLight& f) { return f.matched_id == id; });
}

TEST(SlfAcceptance, SimpleRoomSpot) {
  // 6 x 2 x 6 cell-centred probes over the 10 x 1.5 x 10 m region: the 4 lower ones nearest
  // the middle are inside the downward spot's 30° cone (in its fading edge), the rest are dark.
  const Capture c = capture("simple-room", {6, 2, 6}, 128, 32);
  const auto fits = check_scene(c);
  ASSERT_EQ(fits.size(), 1u);
  const FittedLight& spot = fit_for(fits, "spot");
  // Seen by some probes and not by others looking its way: a spot by observation, and the
  // probes bracket its cone.
  EXPECT_TRUE(spot.type_observed);
  EXPECT_EQ(spot.observations, 4);
  EXPECT_LT(angle_deg(spot.model.direction, Vec3(0, -1, 0)), 2.0f);
  EXPECT_LE(spot.cone_half_angle_min, glm::radians(15.0f));
  EXPECT_GE(spot.cone_half_angle_max, glm::radians(15.0f));
}

TEST(SlfAcceptance, StudioPanelsAndSpot) {
  const Capture c = capture("studio", {3, 2, 3}, 128, 32);
  const auto fits = check_scene(c);
  ASSERT_EQ(fits.size(), 3u);
  for (const char* id : {"panel1", "panel2"}) {
    const FittedLight& f = fit_for(fits, id);
    const Light& truth = *c.scene.find_light(id);
    std::printf("[studio] %s: %.3f x %.3f m (declared %.3f x %.3f), normal %.1f deg off\n", id,
                f.model.width, f.model.height, truth.width, truth.height,
                angle_deg(f.model.direction, truth.direction));
    // Resolved and elongated: a rectangle by observation, with its size and radiance.
    EXPECT_TRUE(f.type_observed) << id;
    EXPECT_TRUE(f.size_observed) << id;
    EXPECT_NEAR(f.model.width, truth.width, 0.1f * truth.width) << id;
    EXPECT_NEAR(f.model.height, truth.height, 0.1f * truth.height) << id;
    EXPECT_LT(angle_deg(f.model.direction, truth.direction), 10.0f) << id;
    EXPECT_LT(angle_deg(f.model.tangent, truth.tangent) > 90.0f
                  ? 180.0f - angle_deg(f.model.tangent, truth.tangent)
                  : angle_deg(f.model.tangent, truth.tangent),
              10.0f)
        << id;
    EXPECT_NEAR(luminance(f.model.emission), luminance(truth.emission), 0.05f * 15.0f) << id;
  }
  // The spot's cone covers the whole region: every probe sees it alike, so its type comes from
  // the scene; its intensity towards the probes is observed.
  const FittedLight& spot = fit_for(fits, "spot");
  EXPECT_FALSE(spot.type_observed);
  EXPECT_EQ(spot.observations, 18);
  EXPECT_NEAR(luminance(spot.model.emission), 30.0f, 0.1f * 30.0f);
}

}  // namespace
}  // namespace tilf::ilf
