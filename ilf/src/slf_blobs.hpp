#pragma once
// SLF stage 1, blobs: the bright regions of each probe, each measured as one light's image
// (direction, flux, coverage-weighted pixels, resolved or not; see LightBlob).
#include <tilf/ilf/slf.hpp>

#include <span>
#include <vector>

namespace tilf::ilf::slf {

// What detection learnt of one probe's background.
struct ProbeStats {
  float threshold = INFINITY;  // luminance above which a pixel belongs to a blob
  float bg_luminance = 0.0f;   // solid-angle-weighted medians of the measured pixels
  Rgb bg{0.0f};
};

struct Detection {
  std::vector<LightBlob> blobs;  // brightest flux first
  ProbeStats stats;
};

// One probe's blobs, LightBlob::probe set to probe_index. Throws std::invalid_argument on a
// malformed image or orientation.
Detection detect(const LightProbe& probe, const SlfOptions& o, int probe_index);

// Every probe's blobs (in probe order) and statistics, above a floor set by the brightest
// pixel of the whole set (SlfOptions::set_max_fraction).
struct ProbeBlobs {
  std::vector<LightBlob> blobs;
  std::vector<ProbeStats> stats;  // per probe
};
ProbeBlobs detect_all(std::span<const LightProbe> probes, const SlfOptions& o);

}  // namespace tilf::ilf::slf
