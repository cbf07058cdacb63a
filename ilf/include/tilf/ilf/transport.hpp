#pragma once
// Light transport between UPoints (DESIGN.md §5.3): direct irradiance from the light models
// in closed form with Embree visibility, regularised form factors between patches, and the
// iterative multi-bounce solve L = ρ/π ⊙ (E + G L) for diffuse radiance L.
#include <tilf/ilf/half.hpp>
#include <tilf/ilf/upoints.hpp>
#include <tilf/render/rng.hpp>

#include <array>
#include <cstdint>
#include <span>
#include <vector>

namespace tilf::ilf {

// Irradiance (W/m²) at x with unit normal n from light per unit of its base emission, ignoring
// occlusion: point I·cos/d², spot I·profile·cos_l·cos/d² (the one-sided disk's projected area),
// rect by Lambert's polygon formula on the part above x's horizon. d² is taken as d² + R² (R
// the emitter's radius), which is exact for a sphere and keeps a lamp touching a wall finite.
// Near a spot's cone edge the profile is averaged over the disk's points (each sends its own
// cone, as the renderer's disk does), which softens the pool's edge by the disk's size.
float irradiance_factor(const Light& light, const Vec3& x, const Vec3& n);
// irradiance_factor for many points of one light, with what depends on the light alone (the
// spot's cone cosines, the rect's corners) computed once. light must outlive it.
class IrradianceFactor {
 public:
  explicit IrradianceFactor(const Light& light);
  float operator()(const Vec3& x, const Vec3& n) const;

 private:
  float spot_profile(const Vec3& x, const Vec3& n, float cos_l, float d) const;

  const Light& light_;
  SpotProfile spot_;
  std::array<Vec3, 4> corners_{};
  std::array<Vec3, 32> disk_{};  // equal-area points of the spot's disk
  float sin_coarse_ = 0.0f;      // below: the disk looks small against the profile's edge
  float sin_inner_ = 0.0f, sin_outer_ = 0.0f;  // of the cone's profile edges
};

// False only if light cannot reach any point of the ball (center, radius): behind a
// one-sided rect, or outside a spot's cone (widened by the ball's angular size). Conservative.
bool may_reach(const Light& light, const Vec3& center, float radius);

// The fraction of `samples` shadow rays from `from` to the emitter that arrive (1: one ray to
// its centre; more: stratified over the emitter). rays is incremented per ray.
float visible_fraction(const Light& light, const Vec3& from, const RenderScene& room, int samples,
                       Rng& rng, std::uint64_t& rays);

struct DirectStats {
  std::uint64_t rays = 0;   // shadow rays cast
  std::size_t lit = 0;      // UPoints the light reaches before occlusion
  std::size_t skipped = 0;  // UPoints it cannot reach (behind, outside the cone): no rays
};

// Direct irradiance of light (its base emission: emission, ignoring the state's intensity,
// colour and on) at every UPoint, with visibility from `samples` stratified shadow rays to the
// emitter (1: to its centre). Deterministic for a given seed.
std::vector<Rgb> direct_irradiance(const Light& light, std::span<const UPoint> upoints,
                                   const RenderScene& room, int samples, std::uint64_t seed,
                                   DirectStats* stats = nullptr);

// G[j][k] = V_jk cos_j cos_k A_k / (r² + A_k/π): irradiance at j per unit radiance of k. The
// A_k/π term bounds near neighbours (a patch never receives more than from a disk of its own
// area touching it). Visibility is the fraction of `samples` rays between jittered points of
// the two patches that are unblocked; V is symmetric, so only half the pairs are traced.
// Each row is then scaled so that Σ_k G[j][k]/π is the fraction of j's hemisphere that
// kCoverageSide² stratified cosine-distributed rays find covered by surfaces (1 in a closed
// room).
//
// Stored in half precision (issue 22: the matrix is DCP's largest part, 67 MB of floats at 4096
// UPoints, 34 MB so), each row relative to its largest value: every value is kept within 2^-11
// of itself, and values below 2^-29 of the row's largest read 0.
class FormFactors {
 public:
  static constexpr int kCoverageSide = 12;

  // One row: G[j][k] = row[k].
  class Row {
   public:
    Row(const std::uint16_t* bits, float scale) : bits_(bits), scale_(scale) {}
    float operator[](std::size_t k) const { return from_half_shifted(bits_[k]) * scale_; }

   private:
    const std::uint16_t* bits_;
    float scale_;  // the row's largest value / 2^15, times kHalfShift
  };

  FormFactors() = default;
  FormFactors(std::span<const UPoint> upoints, const RenderScene& room, int samples,
              std::uint64_t seed);
  std::size_t size() const { return n_; }
  Row row(std::size_t j) const { return {bits_.data() + j * n_, scale_[j]}; }
  std::uint64_t rays() const { return rays_; }

 private:
  std::size_t n_ = 0;
  std::vector<std::uint16_t> bits_;  // n_ × n_, to_half(G[j][k] / the row's largest · 2^15)
  std::vector<float> scale_;         // per row
  std::uint64_t rays_ = 0;
};

// A coarse level for the higher bounces: the UPoints grouped into clusters of about
// `per_cluster` neighbours on one surface, and the irradiance at each UPoint per unit radiance
// of each cluster (Σ of G over its members). Light after one bounce is smooth, so bounces
// from the second on gather from clusters: N·M instead of N² per bounce.
class Clusters {
 public:
  Clusters() = default;
  Clusters(std::span<const UPoint> upoints, const FormFactors& g, int per_cluster,
           std::uint64_t seed);
  std::size_t size() const { return members_.size(); }
  const std::vector<std::vector<std::uint32_t>>& members() const { return members_; }
  const float* row(std::size_t j) const { return gc_.data() + j * members_.size(); }

 private:
  std::vector<std::vector<std::uint32_t>> members_;
  std::vector<float> gc_;  // N × M
};

struct SolveOptions {
  int max_bounces = 8;      // indirect bounces after the direct one
  float tolerance = 1e-4f;  // stop when a bounce adds less than this fraction of the total
};

// Radiance L (W sr⁻¹ m⁻²) of diffuse patches with albedo ρ under irradiance E from the lights:
// L = ρ/π ⊙ (E + G L), by Jacobi iteration from L = ρ/π ⊙ E. The first bounce is exact and
// reads only the columns of the patches that the lights reach; later bounces use the
// clusters when given (nullptr: exact), bouncing between them and reaching the patches once.
// Returns the bounces done.
int solve_radiance(const FormFactors& g, const Clusters* clusters, std::span<const Rgb> albedo,
                   std::span<const Rgb> e, const SolveOptions& options, std::vector<Rgb>& l);

}  // namespace tilf::ilf
