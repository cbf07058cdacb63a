// Materials against physics: energy conservation, known albedos (Lambertian, Fresnel at near
// specular roughness), sample/pdf consistency by independent quadrature and histograms,
// reciprocity, and robustness at the edges of the domain. All randomness has fixed seeds.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include <tilf/render/material.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/sampling.hpp>

namespace tilf {
namespace {

constexpr int kSamples = 200'000;
// Normal incidence down to grazing.
constexpr std::array kCosines{1.0f, 0.7f, 0.3f, 0.1f, 0.01f};
constexpr std::array kRoughnesses{0.01f, 0.1f, 0.3f, 0.6f, 1.0f};
// Lobes the quadrature resolves; smoother ones are checked against physics instead.
constexpr std::array kRoughLobes{0.05f, 0.1f, 0.3f, 0.6f, 1.0f};
constexpr std::array kSmoothLobes{0.0f, 0.01f};
const Vec2 kUv(0.25f, 0.75f);

// In the xz-plane, at cos θ = c; wo's azimuth is 0.
Vec3 direction_at(float c) {
  return {std::sqrt(std::max(0.0f, 1.0f - c * c)), 0.0f, c};
}

Vec3 spherical(double theta, double phi) {
  return {static_cast<float>(std::sin(theta) * std::cos(phi)),
          static_cast<float>(std::sin(theta) * std::sin(phi)), static_cast<float>(std::cos(theta))};
}

struct Named {
  std::string name;
  MaterialPtr material;
};

std::string label(const std::string& what, float roughness) {
  return what + " roughness " + std::to_string(roughness);
}

// Microfacet materials spanning the parameter space, optionally with the Lambertians.
std::vector<Named> rough_materials(const std::vector<float>& roughnesses,
                                   bool with_lambertians = true) {
  std::vector<Named> out;
  if (with_lambertians) {
    out.push_back({"lambertian white", make_lambertian(Rgb(1.0f))});
    out.push_back({"lambertian coloured", make_lambertian(Rgb(0.2f, 0.5f, 0.8f))});
  }
  for (const float r : roughnesses) {
    out.push_back({label("conductor f0=1", r), make_conductor(Rgb(1.0f), r)});
    out.push_back({label("conductor f0=(.9,.6,.3)", r), make_conductor(Rgb(0.9f, 0.6f, 0.3f), r)});
    out.push_back({label("plastic white ior 1.5", r), make_plastic(Rgb(1.0f), r, 1.5f)});
    out.push_back(
        {label("plastic coloured ior 2.5", r), make_plastic(Rgb(0.8f, 0.3f, 0.05f), r, 2.5f)});
  }
  return out;
}

// Monte Carlo statistics of sample(): the mean weight estimates the directional albedo
// ∫ eval dωi. Also counts every sample that breaks the interface's promises.
struct SampleStats {
  Rgb mean{0.0f};
  Rgb standard_error{0.0f};
  double accepted = 0.0;  // fraction of calls that returned a sample
  int invalid = 0;        // NaN/Inf/negative weight, or a non-positive or non-finite pdf
  int below = 0;          // wi under the surface
  int inconsistent = 0;   // pdf != pdf(wo, wi) or weight != eval / pdf (non-delta)
};

bool close_rel(double a, double b, double rel) {
  return std::abs(a - b) <= rel * std::max({std::abs(a), std::abs(b), 1e-6});
}

SampleStats sample_stats(const Material& m, const Vec3& wo, std::uint64_t seed, int n = kSamples) {
  Rng rng(seed, 17);
  std::array<double, 3> sum{};
  std::array<double, 3> sum2{};
  int accepted = 0;
  SampleStats st;
  for (int i = 0; i < n; ++i) {
    const float u_lobe = rng.uniform();
    const Vec2 u = rng.uniform2();
    const auto s = m.sample(wo, kUv, u_lobe, u);
    if (!s.valid()) continue;
    ++accepted;
    const bool valid_weight =
        is_finite(s.weight) && s.weight.r >= 0.0f && s.weight.g >= 0.0f && s.weight.b >= 0.0f;
    if (!valid_weight || !(s.pdf > 0.0f) || !std::isfinite(s.pdf)) {
      ++st.invalid;
      continue;
    }
    if (!(s.wi.z > 0.0f)) ++st.below;
    if (!s.delta) {
      const float p = m.pdf(wo, s.wi, kUv);
      const Rgb f = m.eval(wo, s.wi, kUv);
      bool ok = close_rel(s.pdf, p, 1e-4);
      for (int c = 0; c < 3; ++c)
        ok = ok && close_rel(s.weight[c], f[c] / p, 1e-4);
      if (!ok) ++st.inconsistent;
    }
    for (int c = 0; c < 3; ++c) {
      sum[c] += s.weight[c];
      sum2[c] += static_cast<double>(s.weight[c]) * s.weight[c];
    }
  }
  for (int c = 0; c < 3; ++c) {
    const double mean = sum[c] / n;
    const double var = std::max(0.0, sum2[c] / n - mean * mean);
    st.mean[c] = static_cast<float>(mean);
    st.standard_error[c] = static_cast<float>(std::sqrt(var / n));
  }
  st.accepted = static_cast<double>(accepted) / n;
  return st;
}

void expect_valid(const SampleStats& st) {
  EXPECT_EQ(st.invalid, 0);
  EXPECT_EQ(st.below, 0);
  EXPECT_EQ(st.inconsistent, 0);
}

// Jittered stratified quadrature over the half vector h (θh, φh) instead of wi: microfacet
// lobes are as wide as alpha in h whatever wo, while in wi they squeeze against the horizon at
// grazing wo. wi = reflect(wo, h) maps the h with wo·h > 0 one-to-one onto all wi, with
// dωi = 4 (wo·h) dωh. Uses only eval() and pdf(), never sample(), so it checks them on their own.
struct Integral {
  std::array<double, 3> eval{};
  double pdf = 0.0;
};

Integral integrate_hemisphere(const Material& m, const Vec3& wo, std::uint64_t seed,
                              int n_theta = 256, int n_phi = 512) {
  Rng rng(seed, 99);
  const double dtheta = 0.5 * std::numbers::pi / n_theta;
  const double dphi = 2.0 * std::numbers::pi / n_phi;
  Integral out;
  for (int i = 0; i < n_theta; ++i) {
    for (int j = 0; j < n_phi; ++j) {
      const double theta = (i + rng.uniform()) * dtheta;
      const double phi = (j + rng.uniform()) * dphi;
      const Vec3 h = spherical(theta, phi);
      const float cos_oh = glm::dot(wo, h);
      if (cos_oh <= 0.0f) continue;
      const Vec3 wi = 2.0f * cos_oh * h - wo;
      if (wi.z <= 0.0f) continue;
      const double dwi = std::sin(theta) * dtheta * dphi * 4.0 * cos_oh;
      const Rgb f = m.eval(wo, wi, kUv);
      for (int c = 0; c < 3; ++c)
        out.eval[c] += f[c] * dwi;
      out.pdf += m.pdf(wo, wi, kUv) * dwi;
    }
  }
  return out;
}

// Schlick, written out here from the definition rather than taken from the code under test.
double schlick(double f0, double cos_theta) {
  return f0 + (1.0 - f0) * std::pow(1.0 - cos_theta, 5);
}

// Fresnel equations for an air/dielectric interface, unpolarised.
double fresnel_glass(double cos_i, double n) {
  const double sin_t = std::sqrt(1.0 - cos_i * cos_i) / n;
  const double cos_t = std::sqrt(1.0 - sin_t * sin_t);
  const double rs = (cos_i - n * cos_t) / (cos_i + n * cos_t);
  const double rp = (n * cos_i - cos_t) / (n * cos_i + cos_t);
  return 0.5 * (rs * rs + rp * rp);
}

// Upper critical value of χ² with k degrees of freedom at the normal quantile z
// (Wilson–Hilferty).
double chi2_critical(int k, double z) {
  const double a = 2.0 / (9.0 * k);
  return k * std::pow(1.0 - a + z * std::sqrt(a), 3);
}

// ---------------------------------------------------------------------------------------
// (a) Energy (rough lobes: in RoughLobesConserveEnergyAndAgreeWithQuadrature below)

void expect_energy_bounded(const SampleStats& st) {
  for (int ch = 0; ch < 3; ++ch) {
    EXPECT_LE(st.mean[ch], 1.0f + 4.0f * st.standard_error[ch] + 1e-4f) << "channel " << ch;
  }
}

TEST(Material, SmoothLobesAndMirrorReflectNoMoreThanTheyReceive) {
  auto materials = rough_materials({kSmoothLobes.begin(), kSmoothLobes.end()}, false);
  materials.push_back({"mirror", make_mirror(Rgb(1.0f))});
  std::uint64_t seed = 1;
  for (const auto& [name, m] : materials) {
    for (const float c : kCosines) {
      SCOPED_TRACE(name + ", cos θo " + std::to_string(c));
      const SampleStats st = sample_stats(*m, direction_at(c), ++seed);
      expect_valid(st);
      expect_energy_bounded(st);
    }
  }
}

TEST(Material, LambertianAlbedoIsItsParameter) {
  const Rgb albedo(0.2f, 0.5f, 0.8f);
  const auto m = make_lambertian(albedo);
  for (const float c : kCosines) {
    SCOPED_TRACE("cos θo " + std::to_string(c));
    const Vec3 wo = direction_at(c);
    const SampleStats st = sample_stats(*m, wo, 7);
    const Integral q = integrate_hemisphere(*m, wo, 8);
    for (int ch = 0; ch < 3; ++ch) {
      EXPECT_NEAR(st.mean[ch], albedo[ch], 0.01 * albedo[ch]);
      EXPECT_NEAR(q.eval[ch], albedo[ch], 0.01 * albedo[ch]);
    }
    EXPECT_EQ(m->diffuse_albedo(kUv), albedo);
  }
}

TEST(Material, NearlySmoothConductorReflectsSchlickFresnel) {
  const Rgb f0(0.9f, 0.6f, 0.3f);
  const auto m = make_conductor(f0, 0.01f);
  for (const float c : {1.0f, 0.5f, 0.2f}) {
    SCOPED_TRACE("cos θo " + std::to_string(c));
    const SampleStats st = sample_stats(*m, direction_at(c), 11);
    expect_valid(st);
    // Masking at alpha 0.01 costs well under 1% down to 78° from the normal.
    for (int ch = 0; ch < 3; ++ch)
      EXPECT_NEAR(st.mean[ch], schlick(f0[ch], c), 0.01);
  }
  EXPECT_EQ(m->diffuse_albedo(kUv), Rgb(0.0f));
}

TEST(Material, ConductorAlbedoFallsWithRoughness) {
  // With F = 1 only masking-shadowing removes energy, and rougher surfaces mask more.
  float previous = 1.0f + 1e-3f;
  for (const float r : kRoughnesses) {
    SCOPED_TRACE(label("f0=1", r));
    const SampleStats st = sample_stats(*make_conductor(Rgb(1.0f), r), direction_at(1.0f), 13);
    EXPECT_LT(st.mean.r, previous);
    previous = st.mean.r;
  }
  const SampleStats smooth =
      sample_stats(*make_conductor(Rgb(1.0f), 0.01f), direction_at(1.0f), 13);
  EXPECT_NEAR(smooth.mean.r, 1.0f, 0.005f);
}

TEST(Material, GlossyLobeIsTheViewDependentPartAlone) {
  EXPECT_FALSE(make_lambertian(Rgb(0.5f))->glossy_lobe());
  EXPECT_FALSE(make_mirror()->glossy_lobe());  // a delta: eval() shows none of it
  const MaterialPtr plastic = make_plastic(Rgb(0.4f, 0.5f, 0.6f), 0.1f, 1.5f);
  const auto lobe = plastic->glossy_lobe();
  ASSERT_TRUE(lobe);
  EXPECT_EQ(lobe->kind, GlossyLobe::Kind::Dielectric);
  EXPECT_FLOAT_EQ(lobe->roughness, 0.1f);
  EXPECT_FLOAT_EQ(lobe->ior, 1.5f);
  EXPECT_TRUE(make_emissive(plastic, Rgb(1.0f))->glossy_lobe());
  // The lobe alone: the plastic less its (Fresnel-weighted) Lambertian base, which is the
  // same plastic with a black base.
  const MaterialPtr alone = make_glossy_lobe(*lobe);
  const MaterialPtr black_base = make_plastic(Rgb(0.0f), 0.1f, 1.5f);
  const MaterialPtr conductor = make_conductor(Rgb(0.9f, 0.6f, 0.3f), 0.2f);
  const MaterialPtr conductor_lobe = make_glossy_lobe(*conductor->glossy_lobe());
  Rng rng(7, 3);
  for (int k = 0; k < 64; ++k) {
    const Vec3 wo = sample_cosine_hemisphere(rng.uniform2());
    const Vec3 wi = sample_cosine_hemisphere(rng.uniform2());
    EXPECT_EQ(alone->eval(wo, wi, Vec2(0)), black_base->eval(wo, wi, Vec2(0))) << k;
    EXPECT_EQ(conductor_lobe->eval(wo, wi, Vec2(0)), conductor->eval(wo, wi, Vec2(0))) << k;
  }
}

TEST(Material, PlasticWithoutInterfaceIsLambertian) {
  const Rgb diffuse(0.2f, 0.5f, 0.8f);
  for (const float r : {0.01f, 0.3f, 1.0f}) {
    const auto m = make_plastic(diffuse, r, 1.0f);
    for (const float c : kCosines) {
      SCOPED_TRACE(label("ior 1", r) + ", cos θo " + std::to_string(c));
      const SampleStats st = sample_stats(*m, direction_at(c), 17);
      expect_valid(st);
      for (int ch = 0; ch < 3; ++ch)
        EXPECT_NEAR(st.mean[ch], diffuse[ch], 0.01 * diffuse[ch]);
    }
    EXPECT_EQ(m->diffuse_albedo(kUv), diffuse);
  }
}

TEST(Material, BlackPlasticReflectsDielectricFresnel) {
  const auto m = make_plastic(Rgb(0.0f), 0.01f, 1.5f);
  for (const float c : {1.0f, 0.5f}) {
    SCOPED_TRACE("cos θo " + std::to_string(c));
    const SampleStats st = sample_stats(*m, direction_at(c), 19);
    expect_valid(st);
    // 0.04 at normal incidence, 0.089 at 60°.
    const double expected = fresnel_glass(c, 1.5);
    for (int ch = 0; ch < 3; ++ch)
      EXPECT_NEAR(st.mean[ch], expected, 0.02 * expected);
  }
}

TEST(Material, PlasticCoatDimsTheBase) {
  // A white base under glass: the coat takes its Fresnel share, so the total is below one
  // but above the transmitted diffuse part alone.
  const auto m = make_plastic(Rgb(1.0f), 0.3f, 1.5f);
  const SampleStats st = sample_stats(*m, direction_at(1.0f), 23);
  EXPECT_LT(st.mean.g, 1.0f);
  EXPECT_GT(st.mean.g, 0.8f);
}

// ---------------------------------------------------------------------------------------
// (a), (b) and (c) for rough lobes: energy, and sample() against independent quadrature of
// eval() and pdf()

TEST(Material, RoughLobesConserveEnergyAndAgreeWithQuadrature) {
  std::uint64_t seed = 100;
  for (const auto& [name, m] : rough_materials({kRoughLobes.begin(), kRoughLobes.end()})) {
    for (const float c : kCosines) {
      SCOPED_TRACE(name + ", cos θo " + std::to_string(c));
      const Vec3 wo = direction_at(c);
      const SampleStats st = sample_stats(*m, wo, ++seed);
      const Integral q = integrate_hemisphere(*m, wo, ++seed);
      expect_valid(st);
      expect_energy_bounded(st);
      // A wrong pdf biases the mean weight; the quadrature does not use the pdf at all.
      for (int ch = 0; ch < 3; ++ch) {
        EXPECT_NEAR(st.mean[ch], q.eval[ch], 4.0 * st.standard_error[ch] + 2e-3 * q.eval[ch] + 1e-5)
            << "channel " << ch;
      }
      // The pdf's mass over the hemisphere is the fraction of calls that return a sample
      // (the rest reflect below the horizon); never more than one.
      const double p = st.accepted;
      EXPECT_NEAR(q.pdf, p, 4.0 * std::sqrt(p * (1.0 - p) / kSamples) + 2e-3);
      EXPECT_LE(q.pdf, 1.0 + 2e-3);
    }
  }
}

TEST(Material, DiffusePdfIsNormalised) {
  const auto m = make_lambertian(Rgb(0.5f));
  for (const float c : kCosines) {
    const Integral q = integrate_hemisphere(*m, direction_at(c), 5);
    EXPECT_NEAR(q.pdf, 1.0, 1e-3);
  }
}

TEST(Material, ConductorPdfLosesOnlyReflectionsBelowTheHorizon) {
  // At normal incidence visible normals are GGX-distributed normals and wi falls below the
  // surface when θh > 45°; GGX puts the fraction α² / (1 + α²) there (tan²θh > 1).
  for (const float r : {0.1f, 0.3f, 0.6f, 1.0f}) {
    const Integral q = integrate_hemisphere(*make_conductor(Rgb(1.0f), r), direction_at(1.0f), 3);
    EXPECT_NEAR(q.pdf, 1.0 / (1.0 + r * r), 1e-3) << "roughness " << r;
  }
}

// ---------------------------------------------------------------------------------------
// (d) Reciprocity

TEST(Material, SymmetricBrdfsAreReciprocal) {
  std::vector<Named> materials{{"lambertian", make_lambertian(Rgb(0.3f, 0.6f, 0.9f))}};
  for (const float r : kRoughnesses) {
    materials.push_back({label("conductor", r), make_conductor(Rgb(0.9f, 0.6f, 0.3f), r)});
    materials.push_back({label("plastic", r), make_plastic(Rgb(0.7f, 0.4f, 0.1f), r, 1.5f)});
  }
  Rng rng(31, 1);
  for (const auto& [name, m] : materials) {
    SCOPED_TRACE(name);
    int mismatches = 0;
    for (int i = 0; i < 2000; ++i) {
      const Vec3 a = sample_cosine_hemisphere(rng.uniform2());
      const Vec3 b = sample_cosine_hemisphere(rng.uniform2());
      if (a.z < 0.01f || b.z < 0.01f) continue;
      const Rgb fab = m->eval(a, b, kUv) / b.z;
      const Rgb fba = m->eval(b, a, kUv) / a.z;
      for (int c = 0; c < 3; ++c)
        mismatches += close_rel(fab[c], fba[c], 1e-3) ? 0 : 1;
    }
    EXPECT_EQ(mismatches, 0);
  }
}

// ---------------------------------------------------------------------------------------
// (e) Sampled directions follow pdf(): χ² over (θ, φ) bins plus "no sample"

void expect_histogram_matches_pdf(const Material& m, const Vec3& wo, std::uint64_t seed) {
  constexpr int kTheta = 10;
  constexpr int kPhi = 16;
  constexpr int kSub = 24;  // midpoint sub-grid per bin for the expected mass
  const double dtheta = 0.5 * std::numbers::pi / kTheta;
  const double dphi = 2.0 * std::numbers::pi / kPhi;

  std::vector<double> expected(kTheta * kPhi + 1, 0.0);
  for (int i = 0; i < kTheta; ++i) {
    for (int j = 0; j < kPhi; ++j) {
      double mass = 0.0;
      for (int a = 0; a < kSub; ++a) {
        for (int b = 0; b < kSub; ++b) {
          const double theta = (i + (a + 0.5) / kSub) * dtheta;
          const double phi = (j + (b + 0.5) / kSub) * dphi;
          mass += m.pdf(wo, spherical(theta, phi), kUv) * std::sin(theta);
        }
      }
      expected[i * kPhi + j] = mass * dtheta * dphi / (kSub * kSub) * kSamples;
    }
  }
  double total = 0.0;
  for (int k = 0; k < kTheta * kPhi; ++k)
    total += expected[k];
  expected.back() = std::max(0.0, kSamples - total);  // calls that return no sample

  std::vector<double> observed(expected.size(), 0.0);
  Rng rng(seed, 5);
  for (int n = 0; n < kSamples; ++n) {
    const float u_lobe = rng.uniform();
    const auto s = m.sample(wo, kUv, u_lobe, rng.uniform2());
    if (!s.valid()) {
      observed.back() += 1.0;
      continue;
    }
    const double theta = std::acos(std::clamp(static_cast<double>(s.wi.z), -1.0, 1.0));
    double phi = std::atan2(s.wi.y, s.wi.x);
    if (phi < 0.0) phi += 2.0 * std::numbers::pi;
    const int i = std::min(kTheta - 1, static_cast<int>(theta / dtheta));
    const int j = std::min(kPhi - 1, static_cast<int>(phi / dphi));
    observed[i * kPhi + j] += 1.0;
  }

  // Cells expecting fewer than 5 are pooled, as the χ² approximation needs.
  double chi2 = 0.0;
  double pooled_expected = 0.0;
  double pooled_observed = 0.0;
  int cells = 0;
  for (std::size_t k = 0; k < expected.size(); ++k) {
    if (expected[k] < 5.0) {
      pooled_expected += expected[k];
      pooled_observed += observed[k];
      continue;
    }
    chi2 += (observed[k] - expected[k]) * (observed[k] - expected[k]) / expected[k];
    ++cells;
  }
  if (pooled_expected >= 5.0) {
    chi2 +=
        (pooled_observed - pooled_expected) * (pooled_observed - pooled_expected) / pooled_expected;
    ++cells;
  } else {
    EXPECT_LT(pooled_observed, 25.0) << "samples where pdf() says there are none";
  }
  ASSERT_GT(cells, 1);
  EXPECT_LT(chi2, chi2_critical(cells - 1, 3.09)) << cells << " cells";  // p = 1e-3
}

TEST(Material, ConductorSamplesFollowItsPdf) {
  const auto m = make_conductor(Rgb(0.9f), 0.3f);
  for (const float c : {1.0f, 0.7f, 0.3f, 0.01f}) {
    SCOPED_TRACE("cos θo " + std::to_string(c));
    expect_histogram_matches_pdf(*m, direction_at(c), 41);
  }
}

TEST(Material, PlasticAndLambertianSamplesFollowTheirPdfs) {
  const auto plastic = make_plastic(Rgb(0.5f), 0.3f, 1.5f);
  const auto lambertian = make_lambertian(Rgb(0.5f));
  for (const float c : {1.0f, 0.3f, 0.01f}) {
    SCOPED_TRACE("cos θo " + std::to_string(c));
    expect_histogram_matches_pdf(*plastic, direction_at(c), 43);
    expect_histogram_matches_pdf(*lambertian, direction_at(c), 47);
  }
}

// ---------------------------------------------------------------------------------------
// (f) Degenerate inputs

TEST(Material, DegenerateDirectionsGiveZerosNeverNaN) {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  constexpr float kInf = std::numeric_limits<float>::infinity();
  const std::vector<Vec3> bad{{0.0f, 0.0f, -1.0f}, {0.6f, 0.0f, -0.8f}, {1.0f, 0.0f, 0.0f},
                              {0.0f, 0.0f, 0.0f},  {kNaN, 0.0f, 1.0f},  {0.0f, 0.0f, kNaN},
                              {kInf, 0.0f, 1.0f}};
  const Vec3 good = glm::normalize(Vec3(0.3f, -0.2f, 0.9f));
  auto materials = rough_materials({0.0f, 0.3f, 1.0f});
  materials.push_back({"mirror", make_mirror()});
  Rng rng(53, 3);
  for (const auto& [name, m] : materials) {
    for (const Vec3& w : bad) {
      SCOPED_TRACE(name + ", direction (" + std::to_string(w.x) + ", " + std::to_string(w.y) +
                   ", " + std::to_string(w.z) + ")");
      EXPECT_EQ(m->eval(w, good, kUv), Rgb(0.0f));
      EXPECT_EQ(m->eval(good, w, kUv), Rgb(0.0f));
      EXPECT_EQ(m->pdf(w, good, kUv), 0.0f);
      EXPECT_EQ(m->pdf(good, w, kUv), 0.0f);
      for (int i = 0; i < 16; ++i) {
        const float u_lobe = rng.uniform();
        EXPECT_FALSE(m->sample(w, kUv, u_lobe, rng.uniform2()).valid());
      }
    }
  }
}

TEST(Material, ExtremeParametersAndCornersStayFinite) {
  constexpr float kNaN = std::numeric_limits<float>::quiet_NaN();
  const std::vector<Named> materials{
      {"conductor roughness 0", make_conductor(Rgb(1.0f), 0.0f)},
      {"conductor roughness NaN", make_conductor(Rgb(kNaN, 2.0f, -1.0f), kNaN)},
      {"conductor roughness 5", make_conductor(Rgb(0.5f), 5.0f)},
      {"plastic roughness 0", make_plastic(Rgb(1.0f), 0.0f, 1.5f)},
      {"plastic NaN", make_plastic(Rgb(kNaN), kNaN, kNaN)},
      {"plastic huge ior", make_plastic(Rgb(0.5f), 0.2f, 1e30f)},
      {"lambertian out of range", make_lambertian(Rgb(2.0f, -1.0f, kNaN))},
      {"mirror out of range", make_mirror(Rgb(2.0f, -1.0f, kNaN))}};
  constexpr float kAlmostOne = 1.0f - 0x1p-24f;
  const std::vector<Vec2> corners{
      {0.0f, 0.0f}, {kAlmostOne, kAlmostOne}, {0.0f, kAlmostOne}, {kAlmostOne, 0.0f}, {0.5f, 0.5f}};
  const std::vector<Vec3> wos{direction_at(1.0f), direction_at(0.01f), direction_at(1e-6f),
                              glm::normalize(Vec3(1.0f, 0.0f, 1e-20f))};
  for (const auto& [name, m] : materials) {
    for (const Vec3& wo : wos) {
      SCOPED_TRACE(name + ", cos θo " + std::to_string(wo.z));
      for (const Vec2& u : corners) {
        for (const float u_lobe : {0.0f, 0.5f, kAlmostOne}) {
          const auto s = m->sample(wo, kUv, u_lobe, u);
          if (!s.valid()) continue;
          EXPECT_TRUE(is_finite(s.wi) && is_finite(s.weight));
          EXPECT_GE(std::min({s.weight.r, s.weight.g, s.weight.b}), 0.0f);
          EXPECT_TRUE(s.pdf > 0.0f && std::isfinite(s.pdf));
          EXPECT_GT(s.wi.z, 0.0f);
          const Rgb f = m->eval(wo, s.wi, kUv);
          EXPECT_TRUE(is_finite(f) && std::isfinite(m->pdf(wo, s.wi, kUv)));
        }
      }
      for (const Vec3& wi : wos) {
        EXPECT_TRUE(is_finite(m->eval(wo, wi, kUv)));
        EXPECT_TRUE(std::isfinite(m->pdf(wo, wi, kUv)));
      }
    }
    const Rgb d = m->diffuse_albedo(kUv);
    EXPECT_TRUE(is_finite(d) && d.r >= 0.0f && d.g >= 0.0f && d.b >= 0.0f &&
                max_component(d) < 1.0f);
  }
  // Out-of-range albedos are clamped into [0, 1), NaN to 0.
  EXPECT_EQ(make_lambertian(Rgb(2.0f, -1.0f, kNaN))->diffuse_albedo(kUv), Rgb(0.999f, 0.0f, 0.0f));
}

// ---------------------------------------------------------------------------------------
// (g) Mirror

TEST(Material, MirrorReflectsExactly) {
  const Rgb reflectance(0.9f, 0.8f, 0.7f);
  const auto m = make_mirror(reflectance);
  EXPECT_TRUE(m->is_delta());
  EXPECT_EQ(m->diffuse_albedo(kUv), Rgb(0.0f));
  Rng rng(61, 2);
  for (int i = 0; i < 1000; ++i) {
    const Vec3 wo = sample_cosine_hemisphere(rng.uniform2());
    if (wo.z < 1e-3f) continue;
    const float u_lobe = rng.uniform();
    const auto s = m->sample(wo, kUv, u_lobe, rng.uniform2());
    ASSERT_TRUE(s.valid());
    EXPECT_EQ(s.wi, Vec3(-wo.x, -wo.y, wo.z));
    EXPECT_EQ(s.weight, reflectance);
    EXPECT_EQ(s.pdf, 1.0f);
    EXPECT_TRUE(s.delta);
    EXPECT_EQ(m->eval(wo, s.wi, kUv), Rgb(0.0f));
    EXPECT_EQ(m->pdf(wo, s.wi, kUv), 0.0f);
  }
  EXPECT_EQ(make_mirror(Rgb(2.0f))->sample(direction_at(0.5f), kUv, 0.5f, Vec2(0.5f)).weight,
            Rgb(1.0f));
  EXPECT_FALSE(make_mirror(Rgb(0.0f))->sample(direction_at(0.5f), kUv, 0.5f, Vec2(0.5f)).valid());
}

TEST(Material, OnlyTheMirrorIsDelta) {
  EXPECT_FALSE(make_lambertian(Rgb(0.5f))->is_delta());
  EXPECT_FALSE(make_conductor(Rgb(0.5f), 0.0f)->is_delta());
  EXPECT_FALSE(make_plastic(Rgb(0.5f), 0.0f)->is_delta());
}

// The path tracer shades these inline (Material::plain_diffuse): only the constant Lambertian
// that reflects something qualifies, with the albedo it answers with itself.
TEST(Material, OnlyTheConstantLambertianIsPlainDiffuse) {
  const auto plain = make_lambertian(Rgb(0.2f, -1.0f, 1.5f));
  ASSERT_TRUE(plain->plain_diffuse().has_value());
  EXPECT_EQ(*plain->plain_diffuse(), plain->diffuse_albedo(kUv));
  EXPECT_EQ(*plain->plain_diffuse(), Rgb(0.2f, 0.0f, 0.999f));
  for (const auto& m :
       {make_lambertian_textured(Image(1, 1, Rgb(0.5f))), make_conductor(Rgb(0.5f), 0.3f),
        make_plastic(Rgb(0.5f), 0.3f), make_mirror(), make_lambertian(Rgb(0.0f, -1.0f, NAN)),
        make_emissive(make_lambertian(Rgb(0.5f)), Rgb(1.0f))}) {
    EXPECT_FALSE(m->plain_diffuse().has_value());
  }
}

TEST(Material, ScatteringMaterialsEmitNothing) {
  for (const auto& m :
       {make_lambertian(Rgb(0.5f)), make_lambertian_textured(Image(1, 1, Rgb(1.0f))),
        make_conductor(Rgb(0.5f), 0.3f), make_plastic(Rgb(0.5f), 0.3f), make_mirror()}) {
    EXPECT_EQ(m->emission(kUv), Rgb(0.0f));
  }
}

// ---------------------------------------------------------------------------------------
// Textured Lambertian

// 2 x 2 texture; rows from the top of the image, v pointing up (OBJ convention).
Image checker() {
  Image t(2, 2);
  t.at(0, 0) = Rgb(0.1f, 0.0f, 0.0f);  // top left
  t.at(1, 0) = Rgb(0.0f, 0.2f, 0.0f);  // top right
  t.at(0, 1) = Rgb(0.0f, 0.0f, 0.3f);  // bottom left
  t.at(1, 1) = Rgb(0.4f, 0.4f, 0.4f);  // bottom right
  return t;
}

void expect_rgb_near(const Rgb& a, const Rgb& b, float tol) {
  EXPECT_NEAR(a.r, b.r, tol);
  EXPECT_NEAR(a.g, b.g, tol);
  EXPECT_NEAR(a.b, b.b, tol);
}

TEST(Material, TexturedLambertianLooksUpTexelCentres) {
  const auto m = make_lambertian_textured(checker());
  expect_rgb_near(m->diffuse_albedo({0.25f, 0.75f}), Rgb(0.1f, 0.0f, 0.0f), 1e-6f);
  expect_rgb_near(m->diffuse_albedo({0.75f, 0.75f}), Rgb(0.0f, 0.2f, 0.0f), 1e-6f);
  expect_rgb_near(m->diffuse_albedo({0.25f, 0.25f}), Rgb(0.0f, 0.0f, 0.3f), 1e-6f);
  expect_rgb_near(m->diffuse_albedo({0.75f, 0.25f}), Rgb(0.4f, 0.4f, 0.4f), 1e-6f);
}

TEST(Material, TexturedLambertianIsBilinearAndWraps) {
  const auto m = make_lambertian_textured(checker(), Rgb(2.0f));
  const Rgb mean = 0.25f * 2.0f *
                   (Rgb(0.1f, 0.0f, 0.0f) + Rgb(0.0f, 0.2f, 0.0f) + Rgb(0.0f, 0.0f, 0.3f) +
                    Rgb(0.4f, 0.4f, 0.4f));
  expect_rgb_near(m->diffuse_albedo({0.5f, 0.5f}), mean, 1e-6f);
  // The texture's corner is halfway between texels on both wrapped axes.
  expect_rgb_near(m->diffuse_albedo({0.0f, 0.0f}), mean, 1e-6f);
  // Half-way between the top-left and top-right texels.
  expect_rgb_near(m->diffuse_albedo({0.5f, 0.75f}), Rgb(0.1f, 0.2f, 0.0f), 1e-6f);
  // Across the u seam: the top-right and top-left texels again.
  expect_rgb_near(m->diffuse_albedo({0.0f, 0.75f}), Rgb(0.1f, 0.2f, 0.0f), 1e-6f);
  for (const Vec2 uv : {Vec2(0.3f, 0.6f), Vec2(0.9f, 0.1f)}) {
    const Rgb a = m->diffuse_albedo(uv);
    expect_rgb_near(m->diffuse_albedo(uv + Vec2(3.0f, -2.0f)), a, 1e-5f);
    expect_rgb_near(m->diffuse_albedo(uv - Vec2(1.0f, 0.0f)), a, 1e-5f);
  }
  // eval follows the looked-up albedo.
  const Vec3 wo = direction_at(0.8f);
  const Vec3 wi = direction_at(0.6f);
  expect_rgb_near(m->eval(wo, wi, {0.5f, 0.5f}), mean * (0.6f / kPi), 1e-6f);
  const auto s = m->sample(wo, {0.5f, 0.5f}, 0.5f, Vec2(0.3f, 0.7f));
  ASSERT_TRUE(s.valid());
  expect_rgb_near(s.weight, mean, 1e-6f);
}

TEST(Material, TexturedLambertianClampsAndSurvivesBadInput) {
  Image t(1, 1, Rgb(5.0f, -1.0f, std::numeric_limits<float>::quiet_NaN()));
  const auto m = make_lambertian_textured(t);
  EXPECT_EQ(m->diffuse_albedo({0.5f, 0.5f}), Rgb(0.999f, 0.0f, 0.0f));
  const auto plain = make_lambertian_textured(checker());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  for (const Vec2 uv : {Vec2(nan, 0.5f), Vec2(1e30f, -1e30f), Vec2(INFINITY, 0.0f)}) {
    const Rgb a = plain->diffuse_albedo(uv);
    EXPECT_TRUE(is_finite(a) && a.r >= 0.0f && a.g >= 0.0f && a.b >= 0.0f);
  }
  // An empty texture falls back to the tint.
  EXPECT_EQ(make_lambertian_textured(Image(), Rgb(0.5f))->diffuse_albedo(kUv), Rgb(0.5f));
}

}  // namespace
}  // namespace tilf
