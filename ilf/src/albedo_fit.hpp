#pragma once
// DCP's albedo fit (docs/dcp.md): the UPoints' albedo from the capture, ρ fitted per UPoint
// as T ≈ ρ·X over the wall entries linked to it, X the model at unit albedo as the capture saw
// it; two passes (the second with the unobserved patches' radiance filled from the first's
// model, the lights' emission calibrated between them), then rounds against the capture's
// blur of the later bounces.
#include <tilf/ilf/capture_views.hpp>
#include <tilf/ilf/dcp.hpp>
#include <tilf/ilf/snapshot.hpp>
#include <tilf/ilf/transport.hpp>
#include <tilf/ilf/upoints.hpp>
#include <tilf/render/render_scene.hpp>

#include <tbb/parallel_for.h>
#include <algorithm>
#include <span>
#include <utility>
#include <vector>

namespace tilf::ilf::dcp {

// Per UPoint, Σ w·a(e) and Σ w·b(e) over the measured wall entries e linked to it with weight w,
// where terms(e, a, b) returns false to skip e. Summed over fixed chunks of entries added in chunk
// order: the same bits whatever the scheduling.
template <class Terms>
std::pair<std::vector<Rgb>, std::vector<Rgb>> sum_per_upoint(const Ilf& table,
                                                             const EntryLinks& links, std::size_t n,
                                                             const Terms& terms) {
  constexpr std::size_t kChunk = 1 << 16;
  const std::size_t chunks = (table.sample_count() + kChunk - 1) / kChunk;
  std::vector<std::vector<Rgb>> chunk_a(chunks), chunk_b(chunks);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
    chunk_a[c].assign(n, Rgb(0.0f));
    chunk_b[c].assign(n, Rgb(0.0f));
    const std::size_t end = std::min(table.sample_count(), (c + 1) * kChunk);
    for (std::size_t e = c * kChunk; e < end; ++e) {
      if (!table.measured_sample(e) || !links.has_links(e)) continue;
      Rgb a, b;
      if (!terms(e, a, b)) continue;
      for (int q = 0; q < kLinks; ++q) {
        const float w = links.weight(e, q);
        if (!(w > 0.0f)) continue;
        chunk_a[c][links.upoint(e, q)] += w * a;
        chunk_b[c][links.upoint(e, q)] += w * b;
      }
    }
  });
  std::pair<std::vector<Rgb>, std::vector<Rgb>> out{std::vector<Rgb>(n, Rgb(0.0f)),
                                                    std::vector<Rgb>(n, Rgb(0.0f))};
  for (std::size_t c = 0; c < chunks; ++c) {
    for (std::size_t k = 0; k < n; ++k) {
      out.first[k] += chunk_a[c][k];
      out.second[k] += chunk_b[c][k];
    }
  }
  return out;
}

// Per-UPoint values averaged over each UPoint's neighbourhood with weights w·(1 − d²/r²)²;
// `reliable` is 0 where no neighbour weighs anything (value left 0).
struct Smoothed {
  std::vector<Rgb> value;
  std::vector<char> reliable;
};
Smoothed smooth(std::span<const UPoint> upoints,
                const std::vector<std::vector<std::uint32_t>>& neighbours, float radius,
                std::span<const Rgb> value, std::span<const float> weight);

// The second and later bounces: the radiance total less the first bounce ρ·E/π of the
// direct irradiance E.
std::vector<Rgb> later_bounces(std::span<const Rgb> total, std::span<const Rgb> albedo,
                               std::span<const Rgb> direct);

// What the fit reads: the capture, its views and the model's transport.
struct AlbedoInputs {
  const Ilf& table;
  const SnapshotBase& base;  // the entries' links to the UPoints
  CaptureViews& views;       // their albedo is set in the rounds against blur
  std::span<const UPoint> upoints;
  const UPointObservation& observation;
  const FormFactors& g;
  const Clusters& clusters;
  const RenderScene& room;
  const DcpOptions& options;
};

// The fit's state between its stages; lights' emission and report.emission_scale change when
// the emission is calibrated (emission_calibration.hpp).
struct AlbedoFit {
  AlbedoFit(const AlbedoInputs& in, Scene& lights, DcpPrecomputeReport& report);

  // The stages, in order (Dcp::Dcp): pass(0), fill_unobserved(), the emission calibration,
  // pass(1), then refit_against_blur().
  void pass();
  void fill_unobserved();
  void refit_against_blur();

  // Every light's first bounce under the capture state per probe pixel, at the views'
  // current albedo.
  std::vector<std::vector<Rgb>> first_bounces();
  // The model at albedo `at`, every bounce, per probe pixel as the capture saw it (the views'
  // albedo set to `at`, `model` its UPoints' radiance).
  std::vector<Rgb> model_pixels(const std::vector<Rgb>& at);
  // Per UPoint, value summed over its observed neighbourhood, weighted as smooth() weighs.
  std::vector<Rgb> neighbourhood_sum(const std::vector<Rgb>& value) const;
  // Irradiance from the radiance `from` of the other patches.
  std::vector<Rgb> irradiance(const std::vector<Rgb>& from) const;
  // Per UPoint the least-squares ratio of Σ T·X over Σ X² and its weight, smoothed.
  Smoothed smoothed_ratio(const std::vector<Rgb>& tx, const std::vector<Rgb>& xx,
                          std::vector<Rgb>* ratio, std::vector<float>* weight) const;
  // The albedo fitted as T ≈ ρ·X over the entries for which `x_of(e, x)` gives an X.
  template <class XOf>
  Smoothed fit(const XOf& x_of, std::vector<Rgb>* ratio, std::vector<float>* weight) const {
    const Ilf& table = in.table;
    const auto [tx, xx] = sum_per_upoint(table, links, n, [&](std::size_t e, Rgb& a, Rgb& b) {
      const Rgb t = table.sample(e);
      Rgb x(0.0f);
      if (!is_finite(t) || !x_of(e, x)) return false;
      a = t * x;
      b = x * x;
      return true;
    });
    return smoothed_ratio(tx, xx, ratio, weight);
  }

  static constexpr float kMaxAlbedo = 0.95f;

  const AlbedoInputs in;
  Scene& lights;
  DcpPrecomputeReport& report;
  const EntryLinks& links;
  const std::size_t n;                   // UPoints
  std::vector<std::vector<Rgb>> direct;  // per light, direct irradiance at unit state
  std::vector<Rgb> e_direct;             // Σ state × direct
  std::vector<char> seen;                // per UPoint: observed by the capture
  std::vector<Rgb> fill;                 // observed radiance, the model's where unseen
  float radius = 0.0f;                   // of the smoothing neighbourhood, m
  std::vector<std::vector<std::uint32_t>> neighbours;
  std::vector<std::vector<Rgb>> first;  // E/π per light and probe pixel, with its state
  std::vector<Rgb> unit_pixels;         // Σ first
  std::vector<Rgb> e_indirect;          // from fill
  std::vector<Rgb> model;               // the last solve's radiance
  std::vector<Rgb> albedo;
};

}  // namespace tilf::ilf::dcp
