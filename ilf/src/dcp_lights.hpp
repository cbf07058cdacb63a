#pragma once
// DCP's light models: the models under the capture state, how a change compares with the
// state before it, and the checks a light must pass before DCP computes with it.
#include <tilf/ilf/dcp.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/render_scene.hpp>

#include <string>

namespace tilf::ilf::dcp {

// The factor a light's state puts on its base emission.
inline Rgb state_scale(const Light& l) {
  return l.on ? l.intensity * l.color : Rgb(0.0f);
}

bool same_geometry(const Light& a, const Light& b);
bool same_scale(const Light& a, const Light& b);  // intensity, colour, on

// Which aspects of a light check_light checks.
struct LightChecks {
  bool position = true;   // finite, inside the room, not inside a solid
  bool direction = true;  // finite unit vector
  bool emission = true;   // emission, intensity and colour finite and >= 0
};

// The aspects a change from `before` to `now` touches (a geometry change other than position
// and direction, which light states cannot make, checks everything).
LightChecks changed_aspects(const Light& now, const Light& before);

// Lights must be finite, inside the room and not inside a solid; one touching a surface is
// accepted (the closed forms are regularised) with a warning. Only the aspects in `checks`
// are checked: a change is judged on what it changes, so that a stored value it leaves alone
// (a fitted position, say) cannot make the light unchangeable. Throws DcpError naming
// field + ".<aspect>".
void check_light(const Light& l, const std::string& field, const RenderScene& room,
                 const Bounds3& room_bounds, DcpResult& result, LightChecks checks = {});

// The fitted models read as the capture state's (intensity, colour, on) times a base
// emission: intensity and colour 1 and on, the emission divided by the state's scale (a
// channel the state turned off takes the room's declared value). The models' measured
// geometry stands whatever the state says.
Scene models_at_capture(const std::vector<Light>& fitted, const Scene& room,
                        const LightState& capture_state);

}  // namespace tilf::ilf::dcp
