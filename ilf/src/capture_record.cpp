#include <tilf/ilf/capture_record.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "probe_views.hpp"

namespace tilf::ilf {
namespace {

static_assert(kMaxCaptureViews == detail::kMaxViews);

[[noreturn]] void fail(const std::string& field, const std::string& what) {
  throw std::invalid_argument("capture record: " + field + " " + what);
}

// Columns unit and orthogonal within 1e-3, right-handed: a rotation, so that every direction
// maps to a lat-long pixel (a singular matrix would send some to NaN).
bool is_rotation(const Mat3& m) {
  constexpr float kTolerance = 1e-3f;
  for (int c = 0; c < 3; ++c) {
    if (std::abs(glm::length(m[c]) - 1.0f) > kTolerance) return false;
    if (std::abs(glm::dot(m[c], m[(c + 1) % 3])) > kTolerance) return false;
  }
  return glm::determinant(m) > 0.0f;
}

void check_runs(const CapturedProbe& p, const std::string& field) {
  const std::uint64_t pixels = p.pixel_count();
  std::uint64_t end = 0;  // of the previous run
  for (std::size_t r = 0; r < p.masked.size(); ++r) {
    const PixelRun& run = p.masked[r];
    const std::string f = field + "[" + std::to_string(r) + "]";
    if (run.count == 0) fail(f, "is an empty run (count 0)");
    if (run.end() > pixels)
      fail(f, "runs to pixel " + std::to_string(run.end()) + ", past the probe's " +
                  std::to_string(pixels));
    if (r > 0 && run.first < end)
      fail(f, "starts at pixel " + std::to_string(run.first) +
                  ", inside or before the previous run (runs must be sorted and disjoint)");
    end = run.end();
  }
}

void check_probe(const CapturedProbe& p, const std::string& field) {
  if (!is_finite(p.position)) fail(field + ".position", "must be finite");
  for (int c = 0; c < 3; ++c)
    if (!is_finite(p.orientation[c])) fail(field + ".orientation", "must be finite");
  if (!is_rotation(p.orientation)) fail(field + ".orientation", "must be a rotation");
  if (p.height < 1 || p.height > kMaxProbeHeight || p.width != 2 * p.height)
    fail(field + ".width/height", "must be a lat-long size, width = 2 x height, height in [1, " +
                                      std::to_string(kMaxProbeHeight) + "] (is " +
                                      std::to_string(p.width) + " x " + std::to_string(p.height) +
                                      ")");
  check_runs(p, field + ".masked");
}

}  // namespace

void check_capture_record(const CaptureRecord& record) {
  if (record.probes.size() > kMaxCaptureProbes)
    fail("probes", "holds " + std::to_string(record.probes.size()) + ", at most " +
                       std::to_string(kMaxCaptureProbes));
  for (std::size_t i = 0; i < record.probes.size(); ++i)
    check_probe(record.probes[i], "probes[" + std::to_string(i) + "]");
  if (record.views_per_entry < 1 || record.views_per_entry > kMaxCaptureViews)
    fail("views_per_entry", "must be in [1, " + std::to_string(kMaxCaptureViews) + "]");
  if (!(record.footprint_exponent >= 0.0f && record.footprint_exponent <= kMaxFootprintExponent))
    fail("footprint_exponent", "must be in [0, " + std::to_string(kMaxFootprintExponent) + "]");
  if (!(record.light_margin_pixels >= 0.0f && record.light_margin_pixels <= kMaxLightMarginPixels))
    fail("light_margin_pixels", "must be in [0, " + std::to_string(kMaxLightMarginPixels) + "]");
}

std::vector<PixelRun> masked_runs(std::span<const std::uint8_t> valid) {
  std::vector<PixelRun> runs;
  for (std::size_t i = 0; i < valid.size();) {
    if (valid[i] != 0) {
      ++i;
      continue;
    }
    const std::size_t first = i;
    while (i < valid.size() && valid[i] == 0)
      ++i;
    runs.push_back({static_cast<std::uint32_t>(first), static_cast<std::uint32_t>(i - first)});
  }
  return runs;
}

std::vector<std::uint8_t> masked_pixels(std::span<const PixelRun> runs, std::size_t pixels) {
  if (runs.empty()) return {};
  std::vector<std::uint8_t> out(pixels, 0);
  for (const PixelRun& run : runs) {
    const auto begin = out.begin() + static_cast<std::ptrdiff_t>(run.first);
    std::fill(begin, begin + static_cast<std::ptrdiff_t>(run.count), 1);
  }
  return out;
}

}  // namespace tilf::ilf
