#include "albedo_fit.hpp"

#include <tilf/render/rng.hpp>

#include <map>

#include "dcp_lights.hpp"

namespace tilf::ilf::dcp {
namespace {

void add(std::vector<Rgb>& sum, const std::vector<Rgb>& term) {
  for (std::size_t k = 0; k < sum.size(); ++k)
    sum[k] += term[k];
}

}  // namespace

// The second and later bounces: the radiance total less the first bounce ρ·E/π of the
// direct irradiance E.
std::vector<Rgb> later_bounces(std::span<const Rgb> total, std::span<const Rgb> albedo,
                               std::span<const Rgb> direct) {
  std::vector<Rgb> out(total.size());
  for (std::size_t k = 0; k < total.size(); ++k)
    out[k] = glm::max(total[k] - albedo[k] * direct[k] * (1.0f / kPi), Rgb(0.0f));
  return out;
}

Smoothed smooth(std::span<const UPoint> upoints,
                const std::vector<std::vector<std::uint32_t>>& neighbours, float radius,
                std::span<const Rgb> value, std::span<const float> weight) {
  Smoothed out{std::vector<Rgb>(upoints.size(), Rgb(0.0f)), std::vector<char>(upoints.size(), 0)};
  for (std::size_t j = 0; j < upoints.size(); ++j) {
    Rgb sum(0.0f);
    float wsum = 0.0f;
    for (const std::uint32_t k : neighbours[j]) {
      const Vec3 d = upoints[k].position - upoints[j].position;
      const float q = 1.0f - glm::dot(d, d) / (radius * radius);
      const float w = weight[k] * q * q;
      sum += w * value[k];
      wsum += w;
    }
    if (wsum > 0.0f) {
      out.value[j] = sum / wsum;
      out.reliable[j] = 1;
    }
  }
  return out;
}

AlbedoFit::AlbedoFit(const AlbedoInputs& inputs, Scene& fitted_lights,
                     DcpPrecomputeReport& precompute_report)
    : in(inputs),
      lights(fitted_lights),
      report(precompute_report),
      links(inputs.base.links),
      n(inputs.upoints.size()) {
  const DcpOptions& options = in.options;
  // Direct irradiance of each light under the captured state.
  for (std::size_t l = 0; l < lights.lights.size(); ++l) {
    DirectStats st;
    direct.push_back(direct_irradiance(lights.lights[l], in.upoints, in.room, options.light_samples,
                                       Rng::mix(options.seed ^ l), &st));
    report.rays += st.rays;
  }
  e_direct.assign(n, Rgb(0.0f));
  for (std::size_t l = 0; l < direct.size(); ++l) {
    const Rgb sc = state_scale(lights.lights[l]);
    for (std::size_t k = 0; k < n; ++k)
      e_direct[k] += sc * direct[l][k];
  }
  seen.assign(n, 0);
  for (std::size_t k = 0; k < n; ++k)
    seen[k] = in.observation.weight[k] >= 1.0f ? 1 : 0;
  fill = in.observation.radiance;
  for (std::size_t k = 0; k < n; ++k)
    if (!seen[k]) fill[k] = Rgb(0.0f);
  radius = options.albedo_radius * std::sqrt(in.upoints.front().area);
  neighbours = upoint_neighbours(in.upoints, radius);
  first = first_bounces();
  unit_pixels.assign(in.views.pixel_count(), Rgb(0.0f));
  for (const std::vector<Rgb>& f : first)
    add(unit_pixels, f);
  report.emission_scale.assign(lights.lights.size(), 1.0f);
  albedo.assign(n, Rgb(0.0f));
  e_indirect = irradiance(fill);
}

std::vector<std::vector<Rgb>> AlbedoFit::first_bounces() {
  std::vector<std::vector<Rgb>> out;
  for (std::size_t l = 0; l < lights.lights.size(); ++l) {
    DirectStats st;
    out.push_back(in.views.first_bounce(lights.lights[l], in.room, in.options.light_samples,
                                        Rng::mix(in.options.seed ^ l), &st));
    report.rays += st.rays;
    const Rgb sc = state_scale(lights.lights[l]);
    for (Rgb& v : out.back())
      v *= sc;
  }
  return out;
}

std::vector<Rgb> AlbedoFit::irradiance(const std::vector<Rgb>& from) const {
  std::vector<Rgb> e_out(n, Rgb(0.0f));
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t j) {
    const FormFactors::Row row = in.g.row(j);
    Rgb e(0.0f);
    for (std::size_t k = 0; k < n; ++k)
      e += row[k] * from[k];
    e_out[j] = e;
  });
  return e_out;
}

Smoothed AlbedoFit::smoothed_ratio(const std::vector<Rgb>& tx, const std::vector<Rgb>& xx,
                                   std::vector<Rgb>* ratio, std::vector<float>* weight) const {
  ratio->assign(n, Rgb(0.0f));
  weight->assign(n, 0.0f);
  for (std::size_t j = 0; j < n; ++j) {
    if (!seen[j] || !(luminance(xx[j]) > 1e-24f) || !is_finite(xx[j])) continue;
    for (int c = 0; c < 3; ++c)
      (*ratio)[j][c] = xx[j][c] > 0.0f ? tx[j][c] / xx[j][c] : 0.0f;
    (*weight)[j] = luminance(xx[j]);
  }
  Smoothed out = smooth(in.upoints, neighbours, radius, *ratio, *weight);
  for (Rgb& v : out.value)
    v = glm::clamp(v, Rgb(0.0f), Rgb(kMaxAlbedo));
  return out;
}

// The capture is compared with the model as the capture saw it: each wall entry's value T is
// fitted as ρ·X, with X the first bounce at unit albedo through the capture's views plus the
// indirect irradiance (from the observed radiance of the other patches) over π, least squares
// per UPoint over its linked entries. Reading X sharp instead would bias ρ low wherever the
// capture's blur spreads a lit pool. The ratios are then smoothed over a neighbourhood,
// weighted by ΣX²: brightly lit patches measure ρ well. Texture finer than the neighbourhood
// stays in the table and is kept by the propagation (Snapshot::entry).
void AlbedoFit::pass() {
  const CaptureViews& views = in.views;
  const SnapshotBase& base = in.base;
  const auto captured_x = [&](std::size_t e, Rgb& x) {
    if (views.unseen(e)) return false;
    x = base.interpolate(e_indirect, e);
    if (views.viewed(e)) {
      x = x * (1.0f / kPi) + views.blend(unit_pixels, e, base.line(e));
    } else {
      x = (x + base.interpolate(e_direct, e)) * (1.0f / kPi);
    }
    return true;
  };
  std::vector<Rgb> ratio;
  std::vector<float> weight;
  const Smoothed fitted = fit(captured_x, &ratio, &weight);
  albedo = fitted.value;
  // Patches with no lit, observed neighbour borrow their surface's weighted mean.
  std::map<int, std::pair<Rgb, float>> per_surface;
  for (std::size_t j = 0; j < n; ++j) {
    auto& [sum, w] = per_surface[in.upoints[j].surface];
    sum += weight[j] * ratio[j];
    w += weight[j];
  }
  report.borrowed = 0;
  for (std::size_t j = 0; j < n; ++j) {
    if (fitted.reliable[j]) continue;
    ++report.borrowed;
    const auto& [sum, w] = per_surface[in.upoints[j].surface];
    albedo[j] = w > 0.0f ? glm::clamp(sum / w, Rgb(0.0f), Rgb(kMaxAlbedo)) : Rgb(0.5f);
  }
}

// The second pass fills the unobserved patches' radiance in the indirect irradiance with the
// first pass's model prediction.
void AlbedoFit::fill_unobserved() {
  report.bounces = solve_radiance(in.g, &in.clusters, albedo, e_direct, in.options.solve, model);
  for (std::size_t k = 0; k < n; ++k)
    if (!seen[k]) fill[k] = model[k];
  e_indirect = irradiance(fill);
}

// The model at `albedo` as the capture saw it, per probe pixel: every bounce, the later ones
// gathered from the UPoints, the first from the views (whose albedo is set here).
std::vector<Rgb> AlbedoFit::model_pixels(const std::vector<Rgb>& at) {
  in.views.set_albedo(at);
  solve_radiance(in.g, &in.clusters, at, e_direct, in.options.solve, model);
  std::vector<Rgb> pixels = in.views.gather(later_bounces(model, at, e_direct));
  for (const std::vector<Rgb>& f : first_bounces())
    add(pixels, f);
  return pixels;
}

// Per UPoint, Σ over its observed neighbours of q²·value, q = 1 − d²/r² as in smooth().
std::vector<Rgb> AlbedoFit::neighbourhood_sum(const std::vector<Rgb>& value) const {
  std::vector<Rgb> out(n, Rgb(0.0f));
  for (std::size_t j = 0; j < n; ++j) {
    for (const std::uint32_t k : neighbours[j]) {
      if (!seen[k]) continue;
      const Vec3 d = in.upoints[k].position - in.upoints[j].position;
      const float q = 1.0f - glm::dot(d, d) / (radius * radius);
      out[j] += q * q * value[k];
    }
  }
  return out;
}

// The capture blurs every bounce, across surfaces too (a pixel at a dark wall's edge also sees
// the bright ceiling), and that blur inflates the observed radiance gathered above, while the
// fit reads the later bounces sharp. Each round reads the whole model, every bounce at the
// current albedo, through the capture's views, and moves the albedo towards what the capture
// saw over what the model predicts, per UPoint, summed over its neighbourhood as above.
//
// The later bounces grow faster than the albedo (as ρ², ρ³, …), so where they dominate (a
// floor lit by the room, outside the lamp's pool) scaling ρ by seen/model overshoots, and
// rounds would swing ever wider (docs/dcp.md). A round is a Newton step in log space,
// ρ ← ρ·(seen/model)^(1/g), with the neighbourhood's gain g = Δln model / Δln ρ: in the first
// round from the model read again at the albedo raised by kRaise everywhere, then from the
// change the round before made (a secant). Raised everywhere, the gain also counts the
// neighbouring surfaces' albedo (a ceiling lit by the floor reads about 2), which the rounds do
// not move alike; the secant sees how they moved.
void AlbedoFit::refit_against_blur() {
  constexpr float kRaise = 1.05f;
  constexpr float kMaxGain = 8.0f;
  constexpr float kMinMove = 1e-3f;  // in ln ρ: below it the secant keeps the gain it had
  const Ilf& table = in.table;
  const SnapshotBase& base = in.base;
  const CaptureViews& views = in.views;
  // Per UPoint, Σ of the model (per pixel, and per UPoint for entries without views) and Σ T.
  const auto against_capture = [&](const std::vector<Rgb>& pixels,
                                   const std::vector<Rgb>& at_upoints) {
    return sum_per_upoint(table, links, n, [&](std::size_t e, Rgb& a, Rgb& b) {
      a = views.viewed(e) ? views.blend(pixels, e, base.line(e)) : base.interpolate(at_upoints, e);
      b = table.sample(e);
      return is_finite(a) && is_finite(b) && !views.unseen(e);
    });
  };
  std::vector<Rgb> gain(n, Rgb(1.0f)), last_albedo, last_model;
  for (int round = 0; round < in.options.albedo_rounds && !views.empty(); ++round) {
    std::vector<Rgb> raised_near;
    if (round == 0) {
      std::vector<Rgb> raised = albedo;
      for (Rgb& v : raised)
        v *= kRaise;
      raised_near = neighbourhood_sum(against_capture(model_pixels(raised), model).first);
    }
    const auto [model_sum, seen_sum] = against_capture(model_pixels(albedo), model);
    const std::vector<Rgb> model_near = neighbourhood_sum(model_sum);
    const std::vector<Rgb> seen_near = neighbourhood_sum(seen_sum);
    std::vector<Rgb> scaled = albedo;
    for (std::size_t j = 0; j < n; ++j) {
      for (int c = 0; c < 3; ++c) {
        const float m = model_near[j][c];
        if (!(m > 1e-20f) || !(seen_near[j][c] >= 0.0f)) continue;
        float g = gain[j][c];
        if (round == 0) {
          g = std::log(raised_near[j][c] / m) / std::log(kRaise);
        } else {
          const float moved = std::log(albedo[j][c] / last_albedo[j][c]);
          if (std::abs(moved) > kMinMove) g = std::log(m / last_model[j][c]) / moved;
        }
        g = std::isfinite(g) ? std::clamp(g, 1.0f, kMaxGain) : 1.0f;
        gain[j][c] = g;
        const float step = std::pow(seen_near[j][c] / m, 1.0f / g);
        if (std::isfinite(step)) scaled[j][c] = std::clamp(albedo[j][c] * step, 0.0f, kMaxAlbedo);
      }
    }
    last_albedo = std::exchange(albedo, std::move(scaled));
    last_model = model_near;
  }
}

}  // namespace tilf::ilf::dcp
