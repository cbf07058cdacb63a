#include <tilf/ilf/metrics.hpp>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace tilf::ilf {

ErrorMetrics compare(std::span<const Rgb> prediction, std::span<const Rgb> ground_truth) {
  if (prediction.size() != ground_truth.size()) {
    throw std::invalid_argument("compare: prediction and ground truth differ in size");
  }
  ErrorMetrics m;
  // Double accumulators: the tables hold millions of entries.
  glm::dvec3 sum_gt(0.0), sum_sq(0.0);
  double sum_gt_l = 0.0, sum_sq_l = 0.0, max_gt_l = 0.0;
  for (std::size_t i = 0; i < prediction.size(); ++i) {
    const Rgb& p = prediction[i];
    const Rgb& g = ground_truth[i];
    if (!is_finite(p) || !is_finite(g)) continue;
    ++m.count;
    const glm::dvec3 d = glm::dvec3(p) - glm::dvec3(g);
    sum_gt += glm::dvec3(g);
    sum_sq += d * d;
    const double gl = luminance(g);
    const double dl = luminance(p) - gl;
    sum_gt_l += gl;
    sum_sq_l += dl * dl;
    max_gt_l = std::max(max_gt_l, gl);
  }
  if (m.count == 0) return m;
  const double n = static_cast<double>(m.count);
  const glm::dvec3 mean_gt = sum_gt / n;
  const glm::dvec3 rmse = glm::sqrt(sum_sq / n);
  for (int c = 0; c < 3; ++c) {
    m.nrmse[c] = mean_gt[c] > 0.0 ? static_cast<float>(rmse[c] / mean_gt[c]) : 0.0f;
  }
  const double mean_l = sum_gt_l / n;
  const double rmse_l = std::sqrt(sum_sq_l / n);
  m.nrmse_luma = mean_l > 0.0 ? static_cast<float>(rmse_l / mean_l) : 0.0f;
  m.rmse_max = max_gt_l > 0.0 ? static_cast<float>(rmse_l / max_gt_l) : 0.0f;
  if (mean_l > 0.0) {
    const double floor = 0.01 * mean_l;
    double sum_ape = 0.0;
    for (std::size_t i = 0; i < prediction.size(); ++i) {
      if (!is_finite(prediction[i]) || !is_finite(ground_truth[i])) continue;
      const double gl = luminance(ground_truth[i]);
      sum_ape += std::abs(luminance(prediction[i]) - gl) / std::max(gl, floor);
    }
    m.mape = static_cast<float>(100.0 * sum_ape / n);
  }
  return m;
}

ErrorMetrics compare(const Ilf& prediction, const Ilf& ground_truth, bool walls_only) {
  if ((prediction.atlas == nullptr) != (ground_truth.atlas == nullptr))
    throw std::invalid_argument("one ILF is an atlas, the other a table");
  if (prediction.atlas != nullptr) {
    const SurfaceAtlas& pa = *prediction.atlas;
    const SurfaceAtlas& ga = *ground_truth.atlas;
    if (pa.charts.size() != ga.charts.size() || pa.texel_count() != ga.texel_count())
      throw std::invalid_argument("the two atlases have different charts or texels");
    std::vector<Rgb> p, g;
    for (std::size_t t = 0; t < pa.texel_count(); ++t) {
      const std::uint8_t need = walls_only ? kTexelRead | kTexelMeasured : kTexelRead;
      if ((pa.flags[t] & need) != need || (ga.flags[t] & need) != need) continue;
      p.push_back(pa.radiance[t]);
      g.push_back(ga.radiance[t]);
    }
    return compare(p, g);
  }
  if (!(prediction.layout == ground_truth.layout))
    throw std::invalid_argument("the two ILFs have different layouts (region or resolutions)");
  std::vector<Rgb> p, g;
  p.reserve(prediction.table.size());
  g.reserve(prediction.table.size());
  for (std::size_t e = 0; e < prediction.table.size(); ++e) {
    if (walls_only && !judged_wall(prediction, ground_truth, e)) continue;
    p.push_back(prediction.table[e]);
    g.push_back(ground_truth.table[e]);
  }
  return compare(p, g);
}

}  // namespace tilf::ilf
