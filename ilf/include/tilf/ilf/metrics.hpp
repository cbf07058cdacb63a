#pragma once
// Accuracy metrics of DESIGN.md §6, comparing a prediction with a ground truth sample by
// sample (ILF entries or image pixels).
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/math.hpp>

#include <cstddef>
#include <span>

namespace tilf::ilf {

struct ErrorMetrics {
  std::size_t count = 0;
  Rgb nrmse{0.0f};          // RMSE / mean(gt), per channel
  float nrmse_luma = 0.0f;  // the same on luminance
  float mape = 0.0f;        // % on luminance: mean |p - g| / max(g, 0.01 mean(g))
  float rmse_max = 0.0f;    // RMSE of luminance normalised by max(gt luminance)
};

// Samples where either side is not finite are skipped (and not counted). Empty input or an
// all-zero ground truth gives zeros, never NaN.
ErrorMetrics compare(std::span<const Rgb> prediction, std::span<const Rgb> ground_truth);

// Two ILFs entry by entry (same layout, else std::invalid_argument); walls_only keeps the
// entries whose lines meet a wall in both and whose values are measured in both (not filled
// in over a lamp, kHitFilled): DESIGN.md §6, DCP is judged on indirect light. Two atlases are
// compared texel by texel (same charts, else std::invalid_argument), walls_only keeping the
// texels measured in both.
ErrorMetrics compare(const Ilf& prediction, const Ilf& ground_truth, bool walls_only);
// Whether compare(…, walls_only = true) judges entry e: a measured wall in both.
inline bool judged_wall(const Ilf& prediction, const Ilf& ground_truth, std::size_t e) {
  return prediction.hits[e].measured_wall() && ground_truth.hits[e].measured_wall();
}

}  // namespace tilf::ilf
