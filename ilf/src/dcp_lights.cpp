#include "dcp_lights.hpp"

#include <array>
#include <cmath>
#include <cstdio>

namespace tilf::ilf::dcp {
namespace {

std::string format_point(const Vec3& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.3g, %.3g, %.3g)", p.x, p.y, p.z);
  return buf;
}

}  // namespace

bool same_geometry(const Light& a, const Light& b) {
  return a.position == b.position && a.direction == b.direction && a.tangent == b.tangent &&
         a.type == b.type && a.radius == b.radius && a.cone_angle == b.cone_angle &&
         a.falloff == b.falloff && a.width == b.width && a.height == b.height &&
         a.two_sided == b.two_sided && a.emission == b.emission;
}

bool same_scale(const Light& a, const Light& b) {
  return a.intensity == b.intensity && a.color == b.color && a.on == b.on;
}

LightChecks changed_aspects(const Light& now, const Light& before) {
  LightChecks c;
  c.position = now.position != before.position;
  c.direction = now.direction != before.direction || now.tangent != before.tangent;
  c.emission = !same_scale(now, before) || now.emission != before.emission;
  Light rest = now;
  rest.position = before.position, rest.direction = before.direction;
  rest.tangent = before.tangent, rest.emission = before.emission;
  if (!same_geometry(rest, before)) c = {};
  return c;
}

void check_light(const Light& l, const std::string& field, const RenderScene& room,
                 const Bounds3& room_bounds, DcpResult& result, LightChecks checks) {
  const std::string name = "light '" + l.id + "'";
  if (checks.direction && (!is_finite(l.direction) || !(glm::length(l.direction) > 0.5f)))
    throw DcpError(field + ".direction", name + ": direction is not a finite unit vector");
  if (checks.emission &&
      (!is_finite(l.emission) || !std::isfinite(l.intensity) || !is_finite(l.color) ||
       l.intensity < 0.0f || glm::any(glm::lessThan(l.color, Rgb(0.0f))) ||
       glm::any(glm::lessThan(l.emission, Rgb(0.0f))))) {
    throw DcpError(field + ".intensity",
                   name + ": emission, intensity and colour must be finite and >= 0");
  }
  if (!checks.position) return;
  if (!is_finite(l.position))
    throw DcpError(field + ".position", name + ": position is not finite");
  if (!room_bounds.contains(l.position)) {
    throw DcpError(field + ".position", name + ": position " + format_point(l.position) +
                                            " is outside the room " + format_point(room_bounds.lo) +
                                            " - " + format_point(room_bounds.hi));
  }
  // Inside a solid: most axis rays leave through back faces.
  static constexpr std::array<Vec3, 6> axes = {Vec3(1, 0, 0),  Vec3(-1, 0, 0), Vec3(0, 1, 0),
                                               Vec3(0, -1, 0), Vec3(0, 0, 1),  Vec3(0, 0, -1)};
  int inside = 0;
  float nearest = INFINITY;
  std::string nearest_surface;
  for (const Vec3& d : axes) {
    const auto hit = room.intersect(Ray{l.position, d, 0.0f, INFINITY});
    if (!hit) continue;
    if (glm::dot(hit->ng, d) > 0.0f) ++inside;
    if (hit->t < nearest) {
      nearest = hit->t;
      nearest_surface = room.scene().surfaces[hit->surface].name;
    }
  }
  if (inside >= 4) {
    throw DcpError(field + ".position", name + ": position " + format_point(l.position) +
                                            " is inside a solid (surface '" + nearest_surface +
                                            "')");
  }
  const float size = l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
  if (nearest < size) {
    char buf[160];
    std::snprintf(buf, sizeof buf, "%.3g m from surface '%s', closer than its size %.3g m", nearest,
                  nearest_surface.c_str(), size);
    result.warnings.push_back(name + ": " + buf +
                              "; its irradiance there is clamped to that of the emitter's own "
                              "size");
  }
}

Scene models_at_capture(const std::vector<Light>& fitted, const Scene& room,
                        const LightState& capture_state) {
  Scene lights;
  lights.name = "dcp lights";
  lights.lights = fitted;
  for (Light& l : lights.lights) {
    l.intensity = 1.0f;
    l.color = Rgb(1.0f);
    l.on = true;
  }
  LightState known;
  for (const LightChange& c : capture_state.lights) {
    if (lights.find_light(c.id) != nullptr) known.lights.push_back(c);
  }
  for (LightChange& c : known.lights)
    c.position.reset(), c.direction.reset();  // the models' measured geometry stands
  apply_light_state(lights, known);
  for (Light& l : lights.lights) {
    const Rgb scale = state_scale(l);
    const Light* declared = room.find_light(l.id);
    for (int c = 0; c < 3; ++c) {
      if (scale[c] > 1e-6f) {
        l.emission[c] /= scale[c];
      } else if (declared != nullptr) {
        l.emission[c] = declared->emission[c];  // unobservable channel: the scene's value
      }
    }
  }
  return lights;
}

}  // namespace tilf::ilf::dcp
