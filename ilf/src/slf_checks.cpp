#include "slf_checks.hpp"

#include <tilf/render/render_scene.hpp>

#include <algorithm>
#include <numeric>
#include <optional>
#include <string>
#include <utility>

#include "slf_math.hpp"
#include "slf_plane_fit.hpp"
#include "slf_shape_fit.hpp"

namespace tilf::ilf {
namespace slf {
namespace {

float radiance_of(const FittedLight& f) {
  float best = 0.0f;
  for (const LightBlob& b : f.blobs)
    best = std::max(best, luminance(b.resolved ? b.core_radiance : b.peak));
  return best;
}

// The brightest radiance a white diffuse surface at `at` facing along nc could show, lit by
// light fj of radiance lj_rad (nullopt: it does not face it).
std::optional<float> lit_surface_bound(const FittedLight& fj, float lj_rad, const Vec3& at,
                                       const Vec3& nc) {
  const Light& lj = fj.model;
  const Vec3 v = lj.position - at;
  const float dd = glm::length(v);
  if (!(dd > 0.0f)) return std::nullopt;
  const Vec3 w = v / dd;
  const float facing = glm::dot(nc, w);
  if (facing <= 0.05f) return std::nullopt;
  float bound = 0.0f;
  const float jl = luminance(lj.emission);
  if (lj.type == LightType::Point) bound = 2.0f * jl * facing / (kPi * dd * dd);
  if (lj.type == LightType::Rect) {
    const float cj = glm::dot(lj.direction, -w);
    if (cj > 0.0f) bound = 2.0f * jl * lj.width * lj.height * cj * facing / (kPi * dd * dd);
  }
  if (lj.type == LightType::Spot && angle_between(lj.direction, -w) <= fj.cone_half_angle_max) {
    bound = std::max(1e-2f * lj_rad, 2.0f * jl * facing / (kPi * dd * dd));
  }
  return bound;
}

}  // namespace

std::vector<FittedLight> drop_lit_surfaces(std::vector<FittedLight> fits, SlfReport& rep) {
  std::vector<char> secondary(fits.size(), 0);
  std::vector<float> radiances;
  for (const FittedLight& f : fits)
    radiances.push_back(radiance_of(f));
  // Brightest first, so that whether a brighter light is itself a lit surface is settled.
  std::vector<std::size_t> order(fits.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return radiances[a] > radiances[b]; });
  for (const std::size_t c : order) {
    const FittedLight& fc = fits[c];
    const bool resolved = std::any_of(fc.blobs.begin(), fc.blobs.end(),
                                      [](const LightBlob& b) { return b.resolved; });
    if (!resolved) continue;  // its radiance is only bounded below: it may be far brighter
    const float lc = radiances[c];
    const Vec3 nc = fc.model.direction;  // rect normal, or the mean direction towards its probes
    for (std::size_t j = 0; j < fits.size() && !secondary[c]; ++j) {
      if (j == c || secondary[j]) continue;
      const Light& lj = fits[j].model;
      if (!(radiances[j] > lc)) continue;
      const auto bound = lit_surface_bound(fits[j], radiances[j], fc.model.position, nc);
      if (!bound || !(lc <= *bound)) continue;
      secondary[c] = 1;
      rep.messages.push_back("candidate at (" + num(fc.model.position.x) + ", " +
                             num(fc.model.position.y) + ", " + num(fc.model.position.z) +
                             "), radiance " + num(lc) + ", is explained as a surface lit by " +
                             "the light at (" + num(lj.position.x) + ", " + num(lj.position.y) +
                             ", " + num(lj.position.z) + "): dropped");
      for (const LightBlob& b : fc.blobs)
        rep.dropped.push_back(b);
    }
  }
  std::vector<FittedLight> out;
  for (std::size_t c = 0; c < fits.size(); ++c) {
    if (!secondary[c]) out.push_back(std::move(fits[c]));
  }
  return out;
}

}  // namespace slf

std::size_t drop_reflections(std::vector<FittedLight>& fits, const Scene& room, SlfReport* report) {
  const auto glossy = [&](int surface) {
    const int m = room.surfaces[static_cast<std::size_t>(surface)].material;
    return m >= 0 && m < static_cast<int>(room.materials.size()) && room.materials[m] &&
           room.materials[m]->glossy_lobe().has_value();
  };
  bool any = false;
  for (int s = 0; s < static_cast<int>(room.surfaces.size()); ++s)
    any = any || glossy(s);
  if (!any) return 0;
  Scene geometry = room;
  geometry.lights.clear();
  const EmbreeDevice device;
  const RenderScene scene(device, std::move(geometry));
  std::size_t dropped = 0;
  std::vector<FittedLight> kept;
  for (FittedLight& f : fits) {
    std::size_t through = 0;
    std::string surface;
    for (const Vec3& p : f.probe_positions) {
      const Vec3 d = f.model.position - p;
      const float len = glm::length(d);
      if (!(len > 0.0f) || !is_finite(d)) continue;
      const auto hit = scene.intersect(Ray{p, d / len, 0.0f, len});
      if (hit && hit->surface >= 0 && glossy(hit->surface))
        ++through, surface = room.surfaces[static_cast<std::size_t>(hit->surface)].name;
    }
    if (!f.matched_id.empty() || 2 * through <= f.probe_positions.size()) {
      kept.push_back(std::move(f));
      continue;
    }
    if (report != nullptr) {
      report->messages.push_back("light " + f.model.id + ": seen by " + std::to_string(through) +
                                 " of its " + std::to_string(f.probe_positions.size()) +
                                 " probes through glossy surface '" + surface +
                                 "': a reflection, not a light: dropped");
    }
    ++dropped;
  }
  fits = std::move(kept);
  return dropped;
}

std::size_t confine_lights(std::vector<FittedLight>& fits, const Bounds3& room, SlfReport* report,
                           float drop_distance) {
  if (room.empty()) return 0;
  const auto point = [](const Vec3& p) {
    // Appended, not "(" + std::string&&: GCC 12 warns falsely on that (GCC bug 105329).
    std::string s = "(";
    s += slf::num(p.x);
    s += ", ";
    s += slf::num(p.y);
    s += ", ";
    s += slf::num(p.z);
    s += ")";
    return s;
  };
  const std::string box = point(room.lo) + " - " + point(room.hi);
  std::size_t moved = 0;
  std::vector<FittedLight> kept;
  for (FittedLight& f : fits) {
    Light& m = f.model;
    if (!is_finite(m.position) || room.contains(m.position)) {
      kept.push_back(std::move(f));
      continue;
    }
    const Vec3 was = m.position;
    const float outside = glm::length(was - glm::clamp(was, room.lo, room.hi));
    if (f.matched_id.empty() && outside > drop_distance) {
      if (report != nullptr) {
        report->messages.push_back("light " + m.id + ": fitted at " + point(was) + ", " +
                                   slf::num(outside) + " m outside the room " + box +
                                   " and matching no light of the scene: dropped");
      }
      continue;
    }
    const Vec3 extent = room.extent();
    const float size = m.type == LightType::Rect ? 0.0f : std::max(m.radius, 0.0f);
    const float margin = std::min(0.01f + size, 0.25f * std::min({extent.x, extent.y, extent.z}));
    m.position = glm::clamp(was, room.lo + Vec3(margin), room.hi - Vec3(margin));
    if (const auto e = slf::fit_emission(m, slf::observations(f))) m.emission = *e;
    f.moved_into_room = glm::length(m.position - was);
    const std::string message = "light " + m.id + ": fitted at " + point(was) +
                                ", outside the room " + box + "; moved " +
                                slf::num(f.moved_into_room) + " m into it, to " +
                                point(m.position) + ": a denser capture would place it better";
    f.notes.push_back(message);
    if (report != nullptr) report->messages.push_back(message);
    ++moved;
    kept.push_back(std::move(f));
  }
  fits = std::move(kept);
  return moved;
}

}  // namespace tilf::ilf
