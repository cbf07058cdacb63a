#pragma once
// SLF stage 4, checks that a fitted light is a light: lit surfaces (here), reflections in
// glossy surfaces and lights outside the room (drop_reflections, confine_lights in slf.hpp).
#include <tilf/ilf/slf.hpp>

#include <vector>

namespace tilf::ilf::slf {

// Lit surfaces are not lights. A resolved candidate facing a brighter light and no brighter
// than that light could make a white diffuse surface there (L ≤ E/π, E = I cos/D²) is a pool
// of its light: e.g. the floor under a spot, the only bright thing in probes outside the cone.
// A spot's on-axis intensity is not observed (only its value towards the probes), so inside a
// spot's possible cone a candidate 100 × dimmer than the spot counts. Returns the others, in
// order; the dropped ones' blobs go to report.dropped with a message.
std::vector<FittedLight> drop_lit_surfaces(std::vector<FittedLight> fits, SlfReport& report);

}  // namespace tilf::ilf::slf
