#pragma once
// Images cut out of an ILF: what a probe placed anywhere in the region would record, and one
// face of the table for one direction.
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/image.hpp>

namespace tilf::ilf {

// Lat-long view (DESIGN.md §3) at a point of the region: the table for everything but the
// direct lights, which are drawn from their models (so a moved light is drawn where it is).
Image slice_at(const Ilf& ilf, const Vec3& at, int width, int height, bool draw_lights = true);

// The face's cells (width = cells along u, height = cells along v, row 0 at v = 0) for the
// direction bin nearest to (theta, phi): polar angle from the outward normal and azimuth
// from the face's u axis towards its v axis, radians.
Image face_slice(const Ilf& ilf, int face, float theta, float phi);

}  // namespace tilf::ilf
