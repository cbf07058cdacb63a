#pragma once
// Source light fields (DESIGN.md §4, "Source light fields"): the direct lights of a probe set,
// found as bright blobs in the lat-long probes, triangulated across probes by least squares on
// rays and fitted with the explicit light model of tilf::Light, so that direct light at render
// time comes from next-event estimation with that model rather than from the ILF table.
//
// Pipeline: detect_light_blobs (per probe) -> associate blobs across probes -> triangulate_rays
// -> fit (type, size, orientation, emission where the probes can observe them) -> match_lights
// (ids of the scene's lights, and its declared values for what could not be observed).
#include <tilf/render/light.hpp>
#include <tilf/render/light_probe.hpp>
#include <tilf/render/scene.hpp>

#include <optional>
#include <span>
#include <string>
#include <vector>

namespace tilf::ilf {

struct SlfOptions {
  // A pixel belongs to a light when its luminance exceeds
  //   max(median_factor · median, max_fraction · max, min_radiance),
  // median and max taken over the probe's own finite pixels (the median weighted by solid
  // angle, so that the poles' many small pixels do not dominate it). Emitters are typically
  // 2-4 decades above lit walls: in studio the median is 0.13-0.35 and the brightest wall or
  // table ~1, so 20 × the median (3-7) keeps them out and the 15 W·sr⁻¹·m⁻² panels in. The max
  // fraction is small because one room can hold a 4000 W·sr⁻¹·m⁻² spot disk beside such a
  // panel. Where the median is ~0 (a dark room: simple-room) only the max fraction acts, and a
  // probe that cannot see the spot takes the floor it lights for a light: extract_lights drops
  // such lit surfaces after triangulation (see there).
  float median_factor = 20.0f;
  float max_fraction = 1e-3f;
  float min_radiance = 0.0f;
  // A light is also at least this fraction of the brightest pixel any probe saw: lamps outshine
  // the set as a whole even where one probe sees only lit walls or path-tracing noise.
  float set_max_fraction = 1e-3f;
  int min_blob_pixels = 1;  // sub-pixel emitters light a single pixel
  // Centroid weights: a pixel's estimated covered area, saturating at this fraction of the
  // emitter's radiance (1: plain radiance weighting). Radiance gradients across an emitter (a
  // spot seen near its cone's edge is much brighter on the side towards its axis) pull a
  // radiance-weighted centroid off the emitter's centre; an area centroid moves less.
  float centroid_saturation = 0.25f;
  // A blob's ray supports a light hypothesis X when it passes within
  //   association_distance + (association_angle + association_pixels · π / H) · |X - probe|
  // of X, H the probe's height in pixels: a centroid's error is a fraction of a pixel, and the
  // perspective bias of a big panel's centroid grows with range.
  float association_distance = 0.05f;  // m
  float association_angle = 0.0f;      // rad
  float association_pixels = 1.0f;     // probe pixels
  int refine_iterations = 5;           // reassign blobs / re-triangulate rounds
  // Rays whose directions span less than max(min_ray_angle, min_ray_angle_pixels · π / H)
  // (H the coarsest probe's height) cannot fix a depth: triangulation fails.
  float min_ray_angle = glm::radians(0.5f);
  float min_ray_angle_pixels = 1.0f;
  // A blob is resolved when one of its pixels and all 8 neighbours exceed this fraction of its
  // peak: then its core radiance is the emitter's and its size can be measured.
  float resolved_fraction = 0.75f;
  // A resolved light whose in-plane extents differ by more than this ratio is a rectangle.
  float rect_min_aspect = 1.3f;
  // A rectangle's normal counts as observed when every normal whose shape-consistency cost is
  // within twice the best lies within this angle of the best.
  float rect_normal_tolerance = glm::radians(15.0f);
};

// One light-coloured region of one probe.
struct BlobPixel {
  Vec3 direction{0.0f};  // scene frame, unit
  float solid_angle = 0.0f;
  float coverage = 0.0f;  // estimated fraction of the pixel the emitter covers, [0, 1]
};

struct LightBlob {
  // extract_lights: index into its probe span (ids need not be unique); detect_light_blobs:
  // the probe's id.
  int probe = -1;
  Vec3 direction{0.0f};      // centroid (see centroid_saturation), scene frame, unit
  float solid_angle = 0.0f;  // sr of the pixels above threshold
  Rgb mean_radiance{0.0f};   // over those pixels
  Rgb peak{0.0f};            // the brightest pixel
  int pixels = 0;
  // Σ (emitted radiance · Ω) over the blob and a one-pixel ring around it, with the probe's
  // background removed from partially covered pixels: the emitter's L·Ω, which stays right
  // when the emitter is smaller than a pixel (unlike mean_radiance and solid_angle).
  Rgb flux{0.0f};
  bool resolved = false;            // see SlfOptions::resolved_fraction
  Rgb core_radiance{0.0f};          // mean of the resolved core (= emitter radiance), else 0
  float effective_solid_angle = 0;  // luminance(flux) / luminance(core or peak)
  float aspect = 1.0f;              // image-plane extent ratio (≥ 1), resolved blobs only
  std::vector<BlobPixel> samples;   // blob and ring pixels, for shape fits
};

// Blobs of one probe, brightest first (by flux). Components of above-threshold pixels are
// 8-connected, wrap around in azimuth and join across each pole; solid angles come from
// latlong_pixel_solid_angle. Non-finite pixels are left out of the statistics and filled with
// the mean of their finite neighbours (a hole would move a light's centroid). Throws
// std::invalid_argument for an image that is not W × H with W = 2 H (and matching pixel count),
// a non-finite orientation or invalid options.
std::vector<LightBlob> detect_light_blobs(const LightProbe& probe, const SlfOptions& options = {});

struct RayTriangulation {
  Vec3 point{0.0f};
  float rms = 0.0f;  // m, perpendicular distance of the rays from point
};

// Least-squares point nearest to all rays origins[i] + t·dirs[i] (dirs need not be unit;
// weights, if given, scale each ray's squared distance). nullopt when it is not determined:
// fewer than 2 rays, non-finite input, or directions spanning less than min_ray_angle.
// Throws std::invalid_argument only for mismatched span sizes.
std::optional<RayTriangulation> try_triangulate_rays(std::span<const Vec3> origins,
                                                     std::span<const Vec3> dirs,
                                                     float min_ray_angle = glm::radians(0.5f),
                                                     std::span<const float> weights = {});
// The same, throwing std::invalid_argument (with the reason) where the above gives nullopt.
Vec3 triangulate_rays(std::span<const Vec3> origins, std::span<const Vec3> dirs);

struct FittedLight {
  Light model;  // id "slf-N" until matched
  int observations = 0;
  std::vector<int> probes;       // indices into the probe span, one blob each
  float ray_rms = 0.0f;          // m
  std::string matched_id;        // "" when unmatched
  float match_distance = -1.0f;  // m, -1 when unmatched
  // What the probes determined; the rest was assumed (and match_lights takes the scene's).
  bool type_observed = false;
  bool orientation_observed = false;
  bool size_observed = false;
  // Spot: the half-angle lies between the widest angle at which a probe saw the disk and the
  // narrowest at which a probe looking that way did not (max = π when no probe was dark).
  float cone_half_angle_min = 0.0f;
  float cone_half_angle_max = kPi;
  std::vector<LightBlob> blobs;       // parallel to probes
  std::vector<Vec3> probe_positions;  // parallel to probes
  std::vector<std::string> notes;     // how the fit was decided, for reports
  float moved_into_room = 0.0f;       // m, by confine_lights (0: it was inside)
};

// What extract_lights left out, and why.
struct SlfReport {
  // Blobs no other probe corroborates (a light seen once cannot be triangulated), whose rays
  // do not fix a depth, or that belong to a lit surface rather than a light.
  std::vector<LightBlob> dropped;
  std::vector<std::string> messages;
};

// Lights seen by at least two probes, fitted:
//  1. blobs per probe (detect_light_blobs);
//  2. association: seeded from the probe with the most unassigned blobs, each of its blobs is
//     paired with every other probe's, the pair's point taken and the blobs of other probes
//     whose rays pass within the association distance counted; the best-supported hypothesis
//     becomes a light; a blob with no support is reported and dropped. Then, repeatedly, lights
//     are re-triangulated, every blob given to the light whose point its ray passes nearest
//     (one per probe and light) and lights that converged merged;
//  3. triangulation: least squares on the rays, reweighted by 1/distance² so that residuals
//     are angular;
//  4. the model. Resolved, elongated on its own plane → rect: the plane's normal is the one
//     whose back-projections of the blobs agree across probes (moments), the centre is
//     re-triangulated through the back-projected area centroids, the size comes from the
//     projected area and the moments' aspect, orientation_observed when the normal is well
//     determined. Otherwise, seen by some probes and dark for others looking its way, with a
//     cone separating the two → spot (axis, and the cone bracketed). Otherwise → point (type
//     not observed). Radius from Ω·d² = π r² (cos α for a disk); emission from the flux:
//     I = Σ flux·d² / Σ g, g = 1 (point), cos α·profile (spot), A cos α (rect: radiance);
//  5. lit surfaces: a resolved candidate that faces a brighter light and is no brighter than a
//     white diffuse surface lit by it could be (L ≤ 2 I cos / (π D²)) is that light's pool, not
//     a light; inside a spot's possible cone, whose on-axis intensity the probes do not see, a
//     candidate 100 × dimmer than the spot counts as lit. Reported and dropped.
// Not observable from probes alone, so assumed (and taken from the scene by match_lights): a
// spot's exact cone edge and its fade (only bracketed; the fit uses a hard edge midway), hence
// its on-axis intensity; the type of a light every probe sees alike (sphere, disk whose cone
// holds every probe and square panel look the same); the size of an unresolved emitter (the
// fit is an upper bound); a rect's two-sidedness; occlusion versus directionality (a probe may
// be dark because something blocks the light). Throws std::invalid_argument for an empty
// probe span, a probe with a non-finite pose or a malformed image, or invalid options.
std::vector<FittedLight> extract_lights(std::span<const LightProbe> probes,
                                        const SlfOptions& options = {},
                                        SlfReport* report = nullptr);

// One-to-one nearest matching by position (greedy, shortest distance first; pairs farther than
// max_distance stay unmatched). A matched fit takes the scene light's id and, for what the
// probes did not observe (type, orientation, size, a spot's cone and falloff, two-sidedness),
// the scene light's declared values; its emission is then re-derived from the observations
// under the final model. Unmatched fits keep ids "slf-N".
void match_lights(std::vector<FittedLight>& fits, std::span<const Light> scene_lights,
                  float max_distance = INFINITY);

// Unmatched fits that most of their probes see through a glossy surface of the room (the
// segment from the probe to the fit meets, first, a surface whose material has a glossy lobe:
// glossy-room's floor shows the spot's highlight, which triangulates below the floor): a lamp's
// reflection, not a lamp. The surface atlas draws the reflection from the lamp's own model
// (surface_atlas.hpp); a light fitted there would light the room a second time. Dropped, each
// reported in report->messages. Returns how many.
std::size_t drop_reflections(std::vector<FittedLight>& fits, const Scene& room,
                             SlfReport* report = nullptr);

// Fits whose position lies outside the room (room: the box of its surfaces, Scene::bounds).
// A coarse capture can triangulate a lamp past a wall or the ceiling (simple-room at 4×2×4
// probes of 32×16: the spot at y = 8.4 m, the ceiling at 6 m), and DCP can neither light the
// room from there nor accept a change to such a light's position. A fit matched to a scene
// light, or unmatched but within drop_distance of the room (a flush panel fitted just past its
// surface), is moved to the nearest point just inside (1 cm, plus a point or spot's radius,
// capped at a quarter of the room's extent), its emission re-derived from the observations
// there, and noted in its notes and moved_into_room. An unmatched fit farther out is not a
// light of this room (that capture also fits ~70 such phantoms from path-tracing noise; moved
// inside they would shine into the table): it is dropped. Both are reported in
// report->messages. Returns how many were moved.
std::size_t confine_lights(std::vector<FittedLight>& fits, const Bounds3& room,
                           SlfReport* report = nullptr, float drop_distance = 0.5f);

}  // namespace tilf::ilf
