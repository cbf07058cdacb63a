#pragma once
// SLF stage 3, shape fit: one associated light's model (rect, spot or point), its position,
// orientation, size and emission, and what of it the probes observed (FittedLight).
#include <tilf/ilf/slf.hpp>

#include <optional>
#include <span>
#include <vector>

#include "slf_association.hpp"
#include "slf_blobs.hpp"
#include "slf_plane_fit.hpp"

namespace tilf::ilf::slf {

// The model of light `index` (for messages) from its blobs `members`, or nullopt (blobs to
// report.dropped, a message) when their rays no longer fix a depth. A rectangle when the
// blobs are resolved and elongated on their own plane; a spot when one cone around the axis
// separates the probes that see it from those that look its way and see nothing (`stats`:
// each probe's blob threshold); a point otherwise, its type then assumed, not observed.
std::optional<FittedLight> fit_light(const BlobRays& rays, std::vector<int> members,
                                     std::size_t index, std::span<const ProbeStats> stats,
                                     SlfReport& report);

// Emission that reproduces what each probe saw under the model's type, orientation and
// profile: probe k saw L·Ω = flux_k, i.e. an intensity J_k = flux_k · d_k² towards it.
// nullopt when the model says the probes could barely have seen it.
std::optional<Rgb> fit_emission(const Light& m, std::span<const Obs> obs);

}  // namespace tilf::ilf::slf
