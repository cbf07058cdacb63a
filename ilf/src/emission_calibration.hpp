#pragma once
// DCP's emission calibration (docs/dcp.md): each light model's fitted emission scaled so that
// its first bounce matches the capture where it lights the walls, at the albedo of the walls
// no light's first bounce reaches.
#include <span>
#include <vector>

#include "albedo_fit.hpp"

namespace tilf::ilf::dcp {

// Per light, the factor on its fitted emission that makes its first bounce match the capture
// where it lights the walls, at the albedo the walls show around them where only later
// bounces light them: T ≈ ρ·(X_later + Σ_l s_l·X_l) per UPoint (sums over its entries),
// least squares over the channels of the UPoints that have that albedo and whose light is
// mostly first bounce, pulled gently towards 1. The capture alone cannot tell a dim lamp on a
// bright floor from a bright lamp on a dim one; the walls the lamp does not reach can, and a
// moved lamp lights floor of their albedo, not its old pool's. One factor per light: the
// lamp's colour is the model's, measured where the probes saw it. A light that lights no wall
// with such an albedo (a panel lighting every wall) keeps its emission.
std::vector<float> emission_scales(std::span<const Rgb> seen, std::span<const Rgb> later,
                                   std::span<const std::vector<Rgb>> first, const Smoothed& albedo);

// Calibrates fit.lights' emission (fit.report.emission_scale) against the albedo of the walls
// no light's first bounce reaches (under a thousandth of its brightest pixel: a bound a wrong
// emission scale does not move), with the other patches' irradiance fit.e_indirect from the
// first pass's fill; rescales fit.first, fit.unit_pixels and fit.e_direct to match.
void calibrate_emission(AlbedoFit& fit);

}  // namespace tilf::ilf::dcp
