// Source light fields (DESIGN.md §4, docs/slf.md): the direct lights of a probe set, as a
// short list of stages, each in its own file (slf_blobs, slf_association, slf_shape_fit,
// slf_checks, slf_matching).
#include <tilf/ilf/slf.hpp>

#include <stdexcept>
#include <string>
#include <utility>

#include "slf_association.hpp"
#include "slf_blobs.hpp"
#include "slf_checks.hpp"
#include "slf_shape_fit.hpp"
#include "slf_triangulation.hpp"

namespace tilf::ilf {
namespace {

void validate(const SlfOptions& o) {
  const auto bad = [](const std::string& what) {
    throw std::invalid_argument("SlfOptions: " + what);
  };
  if (!(o.median_factor >= 0.0f) || !std::isfinite(o.median_factor)) bad("median_factor < 0");
  if (!(o.max_fraction >= 0.0f && o.max_fraction <= 1.0f)) bad("max_fraction not in [0, 1]");
  if (!(o.min_radiance >= 0.0f) || !std::isfinite(o.min_radiance)) bad("min_radiance < 0");
  if (o.min_blob_pixels < 1) bad("min_blob_pixels < 1");
  const float assoc = o.association_distance + o.association_angle + o.association_pixels;
  if (!(o.association_distance >= 0.0f) || !(o.association_angle >= 0.0f) ||
      !(o.association_pixels >= 0.0f) || !(assoc > 0.0f) || !std::isfinite(assoc)) {
    bad("association_distance, _angle and _pixels must be >= 0, not all 0");
  }
  if (!(o.centroid_saturation > 0.0f && o.centroid_saturation <= 1.0f)) {
    bad("centroid_saturation not in (0, 1]");
  }
  if (o.refine_iterations < 0) bad("refine_iterations < 0");
  if (!(o.min_ray_angle > 0.0f && o.min_ray_angle < 0.5f * kPi)) {
    bad("min_ray_angle not in (0, pi/2)");
  }
  if (!(o.min_ray_angle_pixels >= 0.0f) || !std::isfinite(o.min_ray_angle_pixels)) {
    bad("min_ray_angle_pixels < 0");
  }
  if (!(o.resolved_fraction > 0.0f && o.resolved_fraction <= 1.0f)) {
    bad("resolved_fraction not in (0, 1]");
  }
  if (!(o.rect_min_aspect >= 1.0f) || !std::isfinite(o.rect_min_aspect)) bad("rect_min_aspect < 1");
  if (!(o.rect_normal_tolerance > 0.0f)) bad("rect_normal_tolerance <= 0");
}

}  // namespace

std::vector<LightBlob> detect_light_blobs(const LightProbe& probe, const SlfOptions& options) {
  validate(options);
  return slf::detect(probe, options, probe.id).blobs;
}

std::vector<FittedLight> extract_lights(std::span<const LightProbe> probes, const SlfOptions& o,
                                        SlfReport* report) {
  validate(o);
  if (probes.empty()) throw std::invalid_argument("extract_lights: no probes");
  SlfReport local_report;
  SlfReport& rep = report != nullptr ? *report : local_report;

  const slf::ProbeBlobs detected = slf::detect_all(probes, o);
  const slf::BlobRays rays{probes, detected.blobs, o, slf::min_ray_angle(probes, o)};
  const std::vector<std::vector<int>> lights = slf::associate(rays, rep);
  std::vector<FittedLight> fits;
  for (std::size_t j = 0; j < lights.size(); ++j) {
    if (lights[j].size() < 2) continue;  // merged into another, or lost its rays
    if (auto f = slf::fit_light(rays, lights[j], j, detected.stats, rep)) {
      fits.push_back(std::move(*f));
    }
  }
  std::vector<FittedLight> out = slf::drop_lit_surfaces(std::move(fits), rep);
  for (std::size_t c = 0; c < out.size(); ++c)
    out[c].model.id = "slf-" + std::to_string(c);
  return out;
}

}  // namespace tilf::ilf
