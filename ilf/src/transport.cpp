#include <tilf/ilf/transport.hpp>
#include <tilf/render/onb.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/sampling.hpp>

#include <tbb/blocked_range.h>
#include <tbb/combinable.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <array>
#include <cmath>

namespace tilf::ilf {
namespace {

Vec3 bitangent(const Light& l) {
  return glm::cross(l.direction, l.tangent);
}

// Lambert's formula for a polygon of unit radiance seen from x with normal n, after clipping
// the polygon to x's upper half space: E = ½ Σ Θ_i (n · unit(v_i × v_{i+1})).
float polygon_irradiance(std::span<const Vec3> corners, const Vec3& x, const Vec3& n) {
  std::array<Vec3, 8> clipped{};
  int count = 0;
  const auto height = [&](const Vec3& p) { return glm::dot(p - x, n); };
  for (std::size_t i = 0; i < corners.size(); ++i) {
    const Vec3& a = corners[i];
    const Vec3& b = corners[(i + 1) % corners.size()];
    const float ha = height(a), hb = height(b);
    if (ha > 0.0f) clipped[count++] = a;
    if ((ha > 0.0f) != (hb > 0.0f)) clipped[count++] = a + (b - a) * (ha / (ha - hb));
  }
  if (count < 3) return 0.0f;
  float sum = 0.0f;
  for (int i = 0; i < count; ++i) {
    const Vec3 v0 = clipped[i] - x, v1 = clipped[(i + 1) % count] - x;
    const float l0 = glm::length(v0), l1 = glm::length(v1);
    if (!(l0 > 0.0f && l1 > 0.0f)) return 0.0f;  // x on the polygon's edge
    const Vec3 a = v0 / l0, b = v1 / l1;
    const Vec3 c = glm::cross(a, b);
    const float s = glm::length(c);
    if (s <= 1e-12f) continue;
    const float theta = std::atan2(s, glm::dot(a, b));
    sum += theta * glm::dot(n, c / s);
  }
  return 0.5f * std::abs(sum);
}

Vec3 emitter_point(const Light& l, const Vec2& u) {
  switch (l.type) {
    case LightType::Point:
      return l.position + l.radius * sample_uniform_sphere(u);
    case LightType::Spot: {
      const Onb frame = Onb::from_normal(l.direction);
      const Vec2 d = sample_uniform_disk(u) * l.radius;
      return l.position + frame.to_world(Vec3(d.x, d.y, 0.0f));
    }
    case LightType::Rect:
      return l.position + (u.x - 0.5f) * l.width * l.tangent +
             (u.y - 0.5f) * l.height * bitangent(l);
  }
  return l.position;
}

// Stratified samples on a sqrt(n) × sqrt(n) grid (n rounded to the grid), jittered.
Vec2 stratum(int i, int side, Rng& rng) {
  return (Vec2(static_cast<float>(i % side), static_cast<float>(i / side)) + rng.uniform2()) /
         static_cast<float>(side);
}

}  // namespace

IrradianceFactor::IrradianceFactor(const Light& light) : light_(light), spot_(light) {
  if (light.type == LightType::Spot) {
    sin_outer_ = std::sqrt(std::max(0.0f, 1.0f - spot_.cos_outer * spot_.cos_outer));
    sin_inner_ = std::sqrt(std::max(0.0f, 1.0f - spot_.cos_inner * spot_.cos_inner));
    // A sunflower pattern: equal areas, no preferred direction.
    const Onb frame = Onb::from_normal(light.direction);
    constexpr float kGolden = 2.39996323f;
    for (std::size_t k = 0; k < disk_.size(); ++k) {
      const float r = light.radius *
                      std::sqrt((static_cast<float>(k) + 0.5f) / static_cast<float>(disk_.size()));
      const float phi = kGolden * static_cast<float>(k);
      disk_[k] = light.position + frame.to_world(Vec3(r * std::cos(phi), r * std::sin(phi), 0.0f));
    }
    // The semicircle quadrature where the disk looks smaller than half the profile's edge.
    sin_coarse_ = std::sin(0.5f * (std::acos(spot_.cos_outer) - std::acos(spot_.cos_inner)));
  }
  if (light.type == LightType::Rect) {
    const Vec3 hu = 0.5f * light.width * light.tangent, hv = 0.5f * light.height * bitangent(light);
    corners_ = {light.position - hu - hv, light.position + hu - hv, light.position + hu + hv,
                light.position - hu + hv};
  }
}

float irradiance_factor(const Light& l, const Vec3& x, const Vec3& n) {
  return IrradianceFactor(l)(x, n);
}

float IrradianceFactor::operator()(const Vec3& x, const Vec3& n) const {
  const Light& l = light_;
  const Vec3 to = l.position - x;
  const float d2 = glm::dot(to, to);
  if (!std::isfinite(d2)) return 0.0f;
  switch (l.type) {
    case LightType::Point:
    case LightType::Spot: {
      const float d = std::sqrt(d2);
      if (!(d > 0.0f)) return 0.0f;
      const Vec3 wi = to / d;
      const float cos_x = glm::dot(n, wi);
      if (cos_x <= 0.0f) return 0.0f;
      float intensity = 1.0f;
      if (l.type == LightType::Spot) {
        const float cos_l = -glm::dot(wi, l.direction);
        if (cos_l <= 0.0f) return 0.0f;
        intensity = spot_profile(x, n, cos_l, d) * cos_l;
      }
      return intensity * cos_x / (d2 + l.radius * l.radius);
    }
    case LightType::Rect: {
      const float side = glm::dot(x - l.position, l.direction);
      if (side <= 0.0f && !l.two_sided) return 0.0f;
      return polygon_irradiance(corners_, x, n);
    }
  }
  return 0.0f;
}

float IrradianceFactor::spot_profile(const Vec3& x, const Vec3& n, float cos_l, float d) const {
  // The disk's points see x within its angular radius of the centre's direction: where the
  // profile is flat over that range, the centre's value is every point's.
  // Angles compared through their cosines: angle + spread <= inner, angle - spread >= outer.
  const float sin_s = std::min(1.0f, light_.radius / d);
  const float cos_s = std::sqrt(1.0f - sin_s * sin_s);
  if (sin_s <= sin_inner_ && cos_l >= spot_.cos_inner * cos_s + sin_inner_ * sin_s) return 1.0f;
  if (cos_l <= spot_.cos_outer * cos_s - sin_outer_ * sin_s) return 0.0f;
  if (sin_s <= sin_coarse_) {
    // A disk small against the edge: its points' cones differ by the radial offset across the
    // line of sight, r·cos/d at most, spread by the projected disk's semicircle law
    // (Gauss-Chebyshev nodes of the second kind); the offset is small enough for
    // cos(θ + δ) ≈ cos θ (1 - δ²/2) - sin θ δ.
    static constexpr std::array<float, 3> kNode = {0.0f, 0.5f, 0.8660254f};
    static constexpr std::array<float, 3> kWeight = {1.0f / 3.0f, 0.25f, 1.0f / 12.0f};
    const float sin_l = std::sqrt(std::max(0.0f, 1.0f - cos_l * cos_l));
    const float spread = sin_s * cos_l;
    float sum = kWeight[0] * spot_(cos_l);
    for (std::size_t i = 1; i < kNode.size(); ++i) {
      const float delta = spread * kNode[i];
      const float c = cos_l * (1.0f - 0.5f * delta * delta);
      sum += kWeight[i] * (spot_(c - sin_l * delta) + spot_(c + sin_l * delta));
    }
    return sum;
  }
  // A large disk: its points, weighted by their own geometric terms (the nearer points send
  // x more light and see it nearer their axis).
  float sum = 0.0f, weights = 0.0f;
  for (const Vec3& q : disk_) {
    const Vec3 out = x - q;
    const float len2 = glm::dot(out, out);
    if (!(len2 > 0.0f)) continue;
    const float len = std::sqrt(len2);
    const float c = glm::dot(out, light_.direction) / len;
    const float w = std::max(c, 0.0f) * std::max(-glm::dot(n, out) / len, 0.0f) / len2;
    sum += w * spot_(c);
    weights += w;
  }
  return weights > 0.0f ? sum / weights : 0.0f;
}

bool may_reach(const Light& l, const Vec3& center, float radius) {
  const Vec3 to = center - l.position;
  const float d = glm::length(to);
  if (!std::isfinite(d)) return false;
  const float size = l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
  if (d <= radius + size) return true;
  switch (l.type) {
    case LightType::Point:
      return true;
    case LightType::Spot: {
      const float spread = std::asin(std::min(1.0f, (radius + size) / d));
      const float angle = std::acos(std::clamp(glm::dot(to / d, l.direction), -1.0f, 1.0f));
      return angle - spread < 0.5f * l.cone_angle;
    }
    case LightType::Rect:
      return l.two_sided || glm::dot(to, l.direction) > -radius;
  }
  return true;
}

float visible_fraction(const Light& light, const Vec3& from, const RenderScene& room, int samples,
                       Rng& rng, std::uint64_t& rays) {
  if (samples <= 1) {
    ++rays;
    return room.occluded(from, light.position) ? 0.0f : 1.0f;
  }
  const int side = std::max(1, static_cast<int>(std::lround(std::sqrt(samples))));
  const int n = side * side;
  int open = 0;
  for (int i = 0; i < n; ++i)
    open += room.occluded(from, emitter_point(light, stratum(i, side, rng))) ? 0 : 1;
  rays += static_cast<std::uint64_t>(n);
  return static_cast<float>(open) / static_cast<float>(n);
}

std::vector<Rgb> direct_irradiance(const Light& light, std::span<const UPoint> upoints,
                                   const RenderScene& room, int samples, std::uint64_t seed,
                                   DirectStats* stats) {
  std::vector<Rgb> e(upoints.size(), Rgb(0.0f));
  const Rgb emission = is_finite(light.emission) ? glm::max(light.emission, Rgb(0.0f)) : Rgb(0.0f);
  tbb::combinable<DirectStats> local;
  const IrradianceFactor factor(light);
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, upoints.size(), 64), [&](const auto& r) {
    DirectStats& st = local.local();
    for (std::size_t k = r.begin(); k != r.end(); ++k) {
      const UPoint& u = upoints[k];
      const float f = factor(u.position, u.normal);
      if (!(f > 0.0f) || !std::isfinite(f)) {
        ++st.skipped;
        continue;
      }
      ++st.lit;
      Rng rng(seed, Rng::mix(k));
      const float v = visible_fraction(light, u.position + room.epsilon() * u.normal, room, samples,
                                       rng, st.rays);
      e[k] = emission * (f * v);
    }
  });
  if (stats != nullptr) {
    *stats = {};
    local.combine_each([&](const DirectStats& s) {
      stats->rays += s.rays;
      stats->lit += s.lit;
      stats->skipped += s.skipped;
    });
  }
  return e;
}

FormFactors::FormFactors(std::span<const UPoint> upoints, const RenderScene& room, int samples,
                         std::uint64_t seed)
    : n_(upoints.size()) {
  // Built in floats, then stored in halves row by row.
  std::vector<float> g(n_ * n_, 0.0f);
  const int count = std::max(1, samples);
  tbb::combinable<std::uint64_t> rays;
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_, 16), [&](const auto& r) {
    std::uint64_t& cast = rays.local();
    for (std::size_t j = r.begin(); j != r.end(); ++j) {
      const UPoint& a = upoints[j];
      const float radius_a = std::sqrt(a.area / kPi);
      const Onb frame_a = Onb::from_normal(a.normal);
      for (std::size_t k = j + 1; k < n_; ++k) {
        const UPoint& b = upoints[k];
        const Vec3 d = b.position - a.position;
        const float r2 = glm::dot(d, d);
        if (!(r2 > 0.0f)) continue;
        const Vec3 w = d / std::sqrt(r2);
        const float cos_a = glm::dot(a.normal, w), cos_b = -glm::dot(b.normal, w);
        if (cos_a <= 0.0f || cos_b <= 0.0f) continue;
        int open = 0;
        if (count == 1) {
          open = room.occluded(a.position + room.epsilon() * a.normal,
                               b.position + room.epsilon() * b.normal)
                     ? 0
                     : 1;
        } else {
          Rng rng(seed, Rng::mix(j * n_ + k));
          const Onb frame_b = Onb::from_normal(b.normal);
          const float radius_b = std::sqrt(b.area / kPi);
          for (int s = 0; s < count; ++s) {
            const Vec2 da = sample_uniform_disk(rng.uniform2()) * radius_a;
            const Vec2 db = sample_uniform_disk(rng.uniform2()) * radius_b;
            const Vec3 pa = a.position + frame_a.to_world(Vec3(da.x, da.y, room.epsilon()));
            const Vec3 pb = b.position + frame_b.to_world(Vec3(db.x, db.y, room.epsilon()));
            open += room.occluded(pa, pb) ? 0 : 1;
          }
        }
        cast += static_cast<std::uint64_t>(count);
        if (open == 0) continue;
        const float v = static_cast<float>(open) / static_cast<float>(count) * cos_a * cos_b;
        g[j * n_ + k] = v * b.area / (r2 + b.area * kInvPi);
        g[k * n_ + j] = v * a.area / (r2 + a.area * kInvPi);
      }
    }
  });
  // The pairs miss what a patch sees at short range (the regularisation near corners, the
  // patches' finite size), 3 % on average and up to 60 % at a room's edges, which biases the
  // albedo fitted from the capture. Each row is scaled to the fraction of its hemisphere that
  // rays find covered by surfaces: 1 in a closed room, less where the room is open.
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n_, 16), [&](const auto& r) {
    std::uint64_t& cast = rays.local();
    for (std::size_t j = r.begin(); j != r.end(); ++j) {
      float* row = g.data() + j * n_;
      double sum = 0.0;
      for (std::size_t k = 0; k < n_; ++k)
        sum += row[k];
      if (!(sum > 0.0)) continue;
      const UPoint& a = upoints[j];
      const Onb frame = Onb::from_normal(a.normal);
      Rng rng(seed ^ 0x636f766572ULL, j);
      int covered = 0;
      for (int s = 0; s < kCoverageSide * kCoverageSide; ++s) {
        const Vec3 dir = frame.to_world(sample_cosine_hemisphere(stratum(s, kCoverageSide, rng)));
        const auto hit =
            room.intersect(Ray{a.position + room.epsilon() * a.normal, dir, 0.0f, INFINITY});
        if (hit && hit->surface >= 0) ++covered;
      }
      cast += kCoverageSide * kCoverageSide;
      const double coverage = static_cast<double>(covered) / (kCoverageSide * kCoverageSide);
      const auto scale = static_cast<float>(std::clamp(coverage * kPi / sum, 0.25, 4.0));
      for (std::size_t k = 0; k < n_; ++k)
        row[k] *= scale;
    }
  });
  rays.combine_each([&](std::uint64_t c) { rays_ += c; });
  bits_.assign(n_ * n_, 0);
  scale_.assign(n_, 0.0f);
  tbb::parallel_for(std::size_t{0}, n_, [&](std::size_t j) {
    const float* row = g.data() + j * n_;
    const float largest = *std::max_element(row, row + n_);
    if (!(largest > 0.0f)) return;
    const float unit = largest * 0x1p-15f;  // the largest value maps to 2^15
    scale_[j] = unit * kHalfShift;
    std::uint16_t* out = bits_.data() + j * n_;
    for (std::size_t k = 0; k < n_; ++k)
      out[k] = to_half(row[k] / unit);
  });
}

Clusters::Clusters(std::span<const UPoint> upoints, const FormFactors& g, int per_cluster,
                   std::uint64_t seed) {
  const std::size_t n = upoints.size();
  if (n == 0) return;
  // Seeds: every per_cluster-th UPoint of the stratified sweep (neighbours along the sweep are
  // neighbours on the surface); each UPoint joins the nearest seed on its surface facing its way.
  const std::size_t step = static_cast<std::size_t>(std::max(1, per_cluster));
  std::vector<std::uint32_t> seeds;
  for (std::size_t k = (Rng::mix(seed) % step); k < n; k += step)
    seeds.push_back(static_cast<std::uint32_t>(k));
  if (seeds.empty()) seeds.push_back(0);
  const float spacing = std::sqrt(upoints.front().area);
  const auto near =
      upoint_neighbours(upoints, 3.0f * spacing * std::sqrt(static_cast<float>(step)));
  std::vector<int> seed_of(n, -1);
  for (std::size_t c = 0; c < seeds.size(); ++c)
    seed_of[seeds[c]] = static_cast<int>(c);
  members_.assign(seeds.size(), {});
  for (std::size_t j = 0; j < n; ++j) {
    int best = -1;
    float best_d2 = INFINITY;
    const auto consider = [&](std::uint32_t k) {
      if (seed_of[k] < 0 || upoints[k].surface != upoints[j].surface ||
          glm::dot(upoints[k].normal, upoints[j].normal) < 0.5f)
        return;
      const Vec3 d = upoints[k].position - upoints[j].position;
      if (glm::dot(d, d) < best_d2) best_d2 = glm::dot(d, d), best = seed_of[k];
    };
    for (const std::uint32_t k : near[j])
      consider(k);
    if (best < 0)
      for (const std::uint32_t k : seeds)
        consider(k);
    if (best < 0) {  // no seed on this surface: the UPoint is its own cluster
      best = static_cast<int>(members_.size());
      members_.emplace_back();
    }
    members_[best].push_back(static_cast<std::uint32_t>(j));
  }
  std::erase_if(members_, [](const auto& m) { return m.empty(); });
  const std::size_t m = members_.size();
  gc_.assign(n * m, 0.0f);
  tbb::parallel_for(std::size_t{0}, n, [&](std::size_t j) {
    const FormFactors::Row row = g.row(j);
    for (std::size_t c = 0; c < m; ++c) {
      float sum = 0.0f;
      for (const std::uint32_t k : members_[c])
        sum += row[k];
      gc_[j * m + c] = sum;
    }
  });
}

int solve_radiance(const FormFactors& g, const Clusters* clusters, std::span<const Rgb> albedo,
                   std::span<const Rgb> e, const SolveOptions& options, std::vector<Rgb>& l) {
  const std::size_t n = g.size();
  std::vector<Rgb> rho_pi(n);
  for (std::size_t k = 0; k < n; ++k)
    rho_pi[k] = albedo[k] * kInvPi;
  l.assign(n, Rgb(0.0f));
  for (std::size_t k = 0; k < n; ++k)
    l[k] = rho_pi[k] * e[k];
  double total = 0.0;
  for (const Rgb& v : l)
    total += luminance(v);
  const bool clustered = clusters != nullptr && clusters->size() > 0;
  std::vector<Rgb> bounce = l, next(n);
  int done = 0;
  // Exact bounces: next_j = ρ_j/π Σ_k G_jk bounce_k over the patches that carry light; only
  // the first when clustered.
  for (; done < options.max_bounces && (done == 0 || !clustered); ++done) {
    std::vector<std::uint32_t> lit;
    for (std::size_t k = 0; k < n; ++k)
      if (bounce[k] != Rgb(0.0f)) lit.push_back(static_cast<std::uint32_t>(k));
    tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 32), [&](const auto& r) {
      for (std::size_t j = r.begin(); j != r.end(); ++j) {
        const FormFactors::Row row = g.row(j);
        Rgb sum(0.0f);
        for (const std::uint32_t k : lit)
          sum += row[k] * bounce[k];
        next[j] = rho_pi[j] * sum;
      }
    });
    double added = 0.0;
    for (std::size_t k = 0; k < n; ++k) {
      l[k] += next[k];
      added += luminance(next[k]);
    }
    total += added;
    bounce.swap(next);
    if (!(added > options.tolerance * total)) return done + 1;
  }
  if (!clustered || done >= options.max_bounces) return done;

  // Later bounces gather from the clusters' mean radiance: next_j = ρ_j/π Σ_c R_jc mean_c.
  // Their cluster means follow mean' = M mean with M_ac = (1/|a|) Σ_{j∈a} ρ_j/π R_jc, so the
  // bounces run between clusters and reach the patches once, summed: l += ρ/π ⊙ R Σ mean.
  const auto& members = clusters->members();
  const std::size_t m = members.size();
  std::vector<Rgb> mean(m, Rgb(0.0f));
  std::vector<float> size(m);
  for (std::size_t c = 0; c < m; ++c) {
    for (const std::uint32_t k : members[c])
      mean[c] += bounce[k];
    size[c] = static_cast<float>(members[c].size());
    mean[c] /= size[c];
  }
  std::vector<Rgb> transfer(m * m, Rgb(0.0f));  // M, row a
  tbb::parallel_for(std::size_t{0}, m, [&](std::size_t a) {
    Rgb* out = transfer.data() + a * m;
    for (const std::uint32_t j : members[a]) {
      const float* row = clusters->row(j);
      const Rgb w = rho_pi[j] / size[a];
      for (std::size_t c = 0; c < m; ++c)
        out[c] += w * row[c];
    }
  });
  std::vector<Rgb> sum(m, Rgb(0.0f)), next_mean(m);
  for (; done < options.max_bounces; ++done) {
    double added = 0.0;
    for (std::size_t a = 0; a < m; ++a) {
      const Rgb* row = transfer.data() + a * m;
      Rgb v(0.0f);
      for (std::size_t c = 0; c < m; ++c)
        v += row[c] * mean[c];
      next_mean[a] = v;
      added += size[a] * luminance(v);
    }
    for (std::size_t c = 0; c < m; ++c)
      sum[c] += mean[c];
    mean.swap(next_mean);
    total += added;
    if (!(added > options.tolerance * total)) {
      ++done;
      break;
    }
  }
  tbb::parallel_for(tbb::blocked_range<std::size_t>(0, n, 64), [&](const auto& r) {
    for (std::size_t j = r.begin(); j != r.end(); ++j) {
      const float* row = clusters->row(j);
      Rgb v(0.0f);
      for (std::size_t c = 0; c < m; ++c)
        v += row[c] * sum[c];
      l[j] += rho_pi[j] * v;
    }
  });
  return done;
}

}  // namespace tilf::ilf
