#include "emission_calibration.hpp"

#include <algorithm>
#include <cmath>

#include "dcp_lights.hpp"

namespace tilf::ilf::dcp {

std::vector<float> emission_scales(std::span<const Rgb> seen, std::span<const Rgb> later,
                                   std::span<const std::vector<Rgb>> first,
                                   const Smoothed& albedo) {
  const std::size_t lights = first.size();
  std::vector<double> a(lights * lights, 0.0), b(lights, 0.0);
  std::vector<Rgb> x(lights);
  for (std::size_t j = 0; j < seen.size(); ++j) {
    if (!albedo.reliable[j]) continue;
    Rgb direct(0.0f);
    for (std::size_t l = 0; l < lights; ++l)
      direct += first[l][j];
    if (!(luminance(direct) > luminance(later[j]))) continue;
    const Rgb rho = albedo.value[j];
    const Rgb residual = seen[j] - rho * later[j];
    for (std::size_t l = 0; l < lights; ++l)
      x[l] = rho * first[l][j];
    for (std::size_t l = 0; l < lights; ++l) {
      b[l] += glm::dot(Vec3(x[l]), Vec3(residual));
      for (std::size_t m = 0; m < lights; ++m)
        a[l * lights + m] += glm::dot(Vec3(x[l]), Vec3(x[m]));
    }
  }
  constexpr double kPull = 0.02;  // towards 1, relative to the light's own weight
  for (std::size_t l = 0; l < lights; ++l) {
    const double own = a[l * lights + l];
    if (!(own > 1e-30)) {  // the light lights nothing the capture measured: kept as it is
      for (std::size_t m = 0; m < lights; ++m)
        a[l * lights + m] = a[m * lights + l] = 0.0;
      a[l * lights + l] = 1.0, b[l] = 1.0;
      continue;
    }
    a[l * lights + l] += kPull * own, b[l] += kPull * own;
  }
  // Gauss-Seidel: the system is symmetric positive definite, small and nearly diagonal
  // (lights share few walls).
  std::vector<double> s(lights, 1.0);
  for (int sweep = 0; sweep < 100; ++sweep) {
    for (std::size_t l = 0; l < lights; ++l) {
      double v = b[l];
      for (std::size_t m = 0; m < lights; ++m)
        if (m != l) v -= a[l * lights + m] * s[m];
      s[l] = v / a[l * lights + l];
    }
  }
  std::vector<float> scale(lights);
  for (std::size_t l = 0; l < lights; ++l)
    scale[l] = std::isfinite(s[l]) ? static_cast<float>(std::clamp(s[l], 0.25, 4.0)) : 1.0f;
  return scale;
}

void calibrate_emission(AlbedoFit& fit) {
  const CaptureViews& views = fit.in.views;
  const Ilf& table = fit.in.table;
  const std::vector<std::vector<Rgb>>& first = fit.first;
  const std::vector<Rgb>& e_later = fit.e_indirect;
  const std::size_t n = fit.n;
  std::vector<float> dark(first.size(), 0.0f);
  for (std::size_t l = 0; l < first.size(); ++l) {
    for (const Rgb& v : first[l])
      dark[l] = std::max(dark[l], luminance(v));
    dark[l] *= 1e-3f;
  }
  const auto later_of = [&](std::size_t e) {
    return fit.in.base.interpolate(e_later, e) * (1.0f / kPi);
  };
  std::vector<Rgb> ratio;
  std::vector<float> weight;
  const auto unlit_x = [&](std::size_t e, Rgb& x) {
    if (!views.viewed(e) || views.unseen(e)) return false;
    for (std::size_t l = 0; l < first.size(); ++l)
      if (luminance(views.blend(first[l], e, fit.in.base.line(e))) > dark[l]) return false;
    x = later_of(e);
    return true;
  };
  const Smoothed rho = fit.fit(unlit_x, &ratio, &weight);
  // Per UPoint over its viewed entries: Σ T and Σ X_later, then Σ X_l per light.
  const auto viewed_sum = [&](const auto& term_a, const auto& term_b) {
    return sum_per_upoint(table, fit.links, n, [&](std::size_t e, Rgb& a, Rgb& b) {
      if (!is_finite(table.sample(e)) || !views.viewed(e) || views.unseen(e)) return false;
      a = term_a(e);
      b = term_b(e);
      return true;
    });
  };
  const auto [seen_sum, later_sum] =
      viewed_sum([&](std::size_t e) { return table.sample(e); }, later_of);
  std::vector<std::vector<Rgb>> first_sum;
  for (const std::vector<Rgb>& f : first)
    first_sum.push_back(
        viewed_sum([&](std::size_t e) { return views.blend(f, e, fit.in.base.line(e)); },
                   [](std::size_t) { return Rgb(0.0f); })
            .first);
  fit.report.emission_scale = emission_scales(seen_sum, later_sum, first_sum, rho);
  std::fill(fit.unit_pixels.begin(), fit.unit_pixels.end(), Rgb(0.0f));
  std::fill(fit.e_direct.begin(), fit.e_direct.end(), Rgb(0.0f));
  for (std::size_t l = 0; l < fit.first.size(); ++l) {
    const float k = fit.report.emission_scale[l];
    fit.lights.lights[l].emission *= k;
    for (Rgb& v : fit.first[l])
      v *= k;
    for (std::size_t p = 0; p < fit.unit_pixels.size(); ++p)
      fit.unit_pixels[p] += fit.first[l][p];
    const Rgb sc = k * state_scale(fit.lights.lights[l]);
    for (std::size_t j = 0; j < n; ++j)
      fit.e_direct[j] += sc * fit.direct[l][j];
  }
}

}  // namespace tilf::ilf::dcp
