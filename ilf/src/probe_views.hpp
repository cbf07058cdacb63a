#pragma once
// Which probes an ILF entry is made of (ilf::build) and with what weights: shared with DCP,
// which replays the capture's views for its light models (capture_views.hpp).
#include <tilf/render/light.hpp>
#include <tilf/render/light_probe.hpp>
#include <tilf/render/render_scene.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <span>
#include <vector>

namespace tilf::ilf::detail {

inline constexpr int kMaxViews = 8;

struct ProbeView {
  int probe = -1;
  float weight = 0.0f;  // the views of one entry sum to 1
};

struct ViewCandidate {
  float cos_angle;
  int probe;
};

// Views within a fraction of a direction bin count almost equally; farther ones fall off with
// the square of the angle. delta: a third of a bin.
inline float view_delta(int dir_res) {
  return 0.5f * kPi / static_cast<float>(dir_res) / 3.0f;
}

// A probe's pixels that a light model covers, which ilf::build fills in from their
// neighbours: per pixel (row-major), 1 where some light's emitter (a point or spot's disk, a
// rect's rectangle), widened by margin_pixels, reaches the pixel's footprint (the capture's
// box filter puts a lamp's radiance in those pixels alone).
std::vector<std::uint8_t> light_footprints(const Vec3& position, const Mat3& orientation, int width,
                                           int height, std::span<const Light> lights,
                                           float margin_pixels);

// A probe with the direct lights filled in, and which of its pixels were.
struct FilledProbe {
  LightProbe probe;
  std::vector<std::uint8_t> filled;  // per pixel
};

// A probe with the direct lights filled in: the pixels a light covers (light_footprints), and
// those its mask marks unmeasured (LightProbe::valid), take
// the mean of their unfilled neighbours, ring by ring from the outside in. Without this, walls
// seen next to a lamp would blend the lamp's radiance into the wall behind it; direct light
// comes from the models instead.
FilledProbe without_lights(const LightProbe& probe, std::span<const Light> lights,
                           float margin_pixels);

// Whether a probe's lookup in direction d (unit) blends a marked pixel of mask.
inline bool touches(std::span<const std::uint8_t> mask, const Mat3& orientation, int width,
                    int height, const Vec3& d) {
  const LatLongTaps taps = latlong_taps(orientation, width, height, d);
  for (int i = 0; i < 4; ++i)
    if (taps.weight[i] > 0.0f && mask[taps.pixel[i]]) return true;
  return false;
}

// Whether a probe's lookup in direction d (unit) blends a pixel its mask marks unmeasured
// (LightProbe::valid == 0).
inline bool reads_masked(const LightProbe& p, const Vec3& d) {
  if (p.valid.empty()) return false;
  const LatLongTaps taps = p.taps(d);
  for (int i = 0; i < 4; ++i)
    if (taps.weight[i] > 0.0f && taps.pixel[i] < p.valid.size() && p.valid[taps.pixel[i]] == 0)
      return true;
  return false;
}

// Up to k (≤ kMaxViews) probes that see the wall point y unoccluded, nearest in angle to the
// entry's direction dir, with normalised weights, among those usable(probe) accepts; if it
// accepts none that sees y, among all (and *fallback is set). Returns how many; rays counts
// the occlusion tests.
template <class Usable>
int select_views(std::span<const Vec3> probes, const RenderScene& scene, const Vec3& y,
                 const Vec3& dir, int k, float delta, std::vector<ViewCandidate>& cand,
                 std::array<ProbeView, kMaxViews>& out, std::uint64_t& rays, const Usable& usable,
                 bool* fallback = nullptr) {
  k = std::clamp(k, 1, kMaxViews);
  cand.clear();
  for (int i = 0; i < static_cast<int>(probes.size()); ++i)
    cand.push_back({glm::dot(glm::normalize(y - probes[i]), dir), i});
  std::sort(cand.begin(), cand.end(), [](const ViewCandidate& a, const ViewCandidate& b) {
    return a.cos_angle > b.cos_angle;
  });
  const int max_tries = std::min<int>(static_cast<int>(cand.size()), 3 * k + 4);
  bool rejected = false;
  const auto take = [&](bool all) {
    float wsum = 0.0f;
    int taken = 0, tries = 0;
    for (std::size_t t = 0; t < cand.size() && tries < max_tries && taken < k; ++t) {
      if (!all && !usable(cand[t].probe)) {
        rejected = true;
        continue;
      }
      const Vec3& p = probes[cand[t].probe];
      ++rays, ++tries;
      if (scene.occluded(p, y)) continue;
      const float angle = std::acos(std::clamp(cand[t].cos_angle, -1.0f, 1.0f));
      const float w = 1.0f / (angle * angle + delta * delta);
      out[taken++] = {cand[t].probe, w};
      wsum += w;
    }
    for (int t = 0; t < taken; ++t)
      out[t].weight /= wsum;
    return taken;
  };
  const int taken = take(false);
  if (fallback != nullptr) *fallback = false;
  if (taken > 0 || !rejected) return taken;
  if (fallback != nullptr) *fallback = true;
  return take(true);
}

// The linear size of a probe pixel's footprint on a wall point at distance r seen at cosine
// cos_theta, for a lat-long probe of the given image height.
inline float footprint(float r, float cos_theta, int height) {
  return r * (kPi / static_cast<float>(height)) / std::sqrt(std::max(cos_theta, 0.05f));
}

struct TexelCandidate {
  float footprint;
  int probe;
};

// The probes a surface-atlas texel at wall point y (unit normal n on the side the probes see)
// is fused from: among the 3k + 4 with the smallest footprint there, up to k (≤ kMaxViews)
// that see y unoccluded, those clean(probe, direction) accepts (no lamp pixel) preferred,
// weighted by (best footprint / footprint)^exponent, normalised. Returns how many; *clean_out:
// whether they are clean ones. rays counts the occlusion tests.
template <class Clean>
int select_texel_views(std::span<const Vec3> positions, std::span<const int> heights,
                       const RenderScene& scene, const Vec3& y, const Vec3& n, int k,
                       float exponent, std::vector<TexelCandidate>& cand,
                       std::array<ProbeView, kMaxViews>& out, std::uint64_t& rays,
                       const Clean& clean, bool* clean_out) {
  k = std::clamp(k, 1, kMaxViews);
  cand.clear();
  for (int p = 0; p < static_cast<int>(positions.size()); ++p) {
    const Vec3 d = positions[p] - y;
    const float r = glm::length(d);
    const float cos_n = r > 0.0f ? glm::dot(d, n) / r : 0.0f;
    if (cos_n < 1e-3f) continue;  // behind the texel's side
    cand.push_back({footprint(r, cos_n, heights[p]), p});
  }
  const auto tries = std::min<std::ptrdiff_t>(static_cast<std::ptrdiff_t>(cand.size()), 3 * k + 4);
  std::partial_sort(
      cand.begin(), cand.begin() + tries, cand.end(),
      [](const TexelCandidate& a, const TexelCandidate& b) { return a.footprint < b.footprint; });
  std::array<TexelCandidate, kMaxViews> good{}, lamp{};
  int n_good = 0, n_lamp = 0;
  const Vec3 off = y + scene.epsilon() * n;
  for (std::ptrdiff_t q = 0; q < tries && n_good < k; ++q) {
    const int p = cand[q].probe;
    ++rays;
    if (scene.occluded(positions[p], off)) continue;
    if (clean(p, glm::normalize(y - positions[p]))) {
      good[n_good++] = cand[q];
    } else if (n_lamp < k) {
      lamp[n_lamp++] = cand[q];
    }
  }
  *clean_out = n_good > 0;
  const auto& use = n_good > 0 ? good : lamp;
  const int m = n_good > 0 ? n_good : n_lamp;
  float wsum = 0.0f;
  for (int q = 0; q < m; ++q) {
    out[q] = {use[q].probe, std::pow(use[0].footprint / use[q].footprint, exponent)};
    wsum += out[q].weight;
  }
  for (int q = 0; q < m; ++q)
    out[q].weight /= wsum;
  return m;
}

// The k (≤ kMaxViews) probes nearest to the line through x along dir, with normalised weights
// falling off with the square of their distance from it: what ilf::build records, their view
// along dir, for an entry whose wall point no probe sees. Returns how many.
inline int select_parallel_views(std::span<const Vec3> probes, const Vec3& x, const Vec3& dir,
                                 int k, std::vector<ViewCandidate>& cand,
                                 std::array<ProbeView, kMaxViews>& out) {
  cand.clear();
  for (int i = 0; i < static_cast<int>(probes.size()); ++i) {
    const Vec3 d = probes[i] - x;
    const Vec3 perp = d - glm::dot(d, dir) * dir;
    cand.push_back({-glm::dot(perp, perp), i});  // larger is nearer
  }
  k = std::min(std::clamp(k, 1, kMaxViews), static_cast<int>(cand.size()));
  std::partial_sort(
      cand.begin(), cand.begin() + k, cand.end(),
      [](const ViewCandidate& a, const ViewCandidate& b) { return a.cos_angle > b.cos_angle; });
  float wsum = 0.0f;
  for (int t = 0; t < k; ++t) {
    out[t] = {cand[t].probe, 1.0f / (-cand[t].cos_angle + 1e-4f)};
    wsum += out[t].weight;
  }
  for (int t = 0; t < k; ++t)
    out[t].weight /= wsum;
  return k;
}

}  // namespace tilf::ilf::detail
