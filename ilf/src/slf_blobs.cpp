#include "slf_blobs.hpp"

#include <tilf/render/onb.hpp>

#include <algorithm>
#include <numeric>
#include <stdexcept>
#include <string>
#include <utility>

#include "slf_math.hpp"

namespace tilf::ilf::slf {
namespace {

void validate_image(const LightProbe& p, const std::string& who) {
  const Image& im = p.image;
  if (im.width <= 0 || im.height <= 0 || im.width != 2 * im.height ||
      im.pixels.size() != static_cast<std::size_t>(im.width) * im.height) {
    throw std::invalid_argument(who + ": image must be W x H lat-long with W = 2 H (got " +
                                std::to_string(im.width) + "x" + std::to_string(im.height) + ", " +
                                std::to_string(im.pixels.size()) + " pixels)");
  }
}

bool finite_mat(const Mat3& m) {
  return is_finite(m[0]) && is_finite(m[1]) && is_finite(m[2]);
}

// Solid-angle-weighted quantile (the poles' many small pixels would otherwise dominate).
float weighted_quantile(std::vector<std::pair<float, float>>& v, double q) {
  if (v.empty()) return 0.0f;
  std::sort(v.begin(), v.end());
  double total = 0.0;
  for (const auto& e : v)
    total += e.second;
  double acc = 0.0;
  for (const auto& e : v) {
    acc += e.second;
    if (acc >= q * total) return e.first;
  }
  return v.back().first;
}

class UnionFind {
 public:
  explicit UnionFind(std::size_t n) : parent_(n) { std::iota(parent_.begin(), parent_.end(), 0); }
  int find(int i) {
    while (parent_[i] != i) {
      parent_[i] = parent_[parent_[i]];  // path halving
      i = parent_[i];
    }
    return i;
  }
  void unite(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

// Calls f(neighbour index) for the 8-neighbourhood of (x, y) on the sphere: columns wrap in
// azimuth; stepping past the top (bottom) row lands in that row on the far side of the pole.
template <class F>
void for_each_neighbour(int x, int y, int w, int h, F&& f) {
  for (int dy = -1; dy <= 1; ++dy) {
    for (int dx = -1; dx <= 1; ++dx) {
      if (dx == 0 && dy == 0) continue;
      int ny = y + dy;
      int nx = x + dx;
      if (ny < 0 || ny >= h) {
        ny = ny < 0 ? 0 : h - 1;
        nx += w / 2;
      }
      nx = ((nx % w) + w) % w;
      f(ny * w + nx);
    }
  }
}

// A probe's pixels as detection reads them.
struct Pixels {
  int w = 0, h = 0;
  std::vector<float> omega;  // solid angle per row
  std::vector<Rgb> px;       // the image, missing pixels filled where a neighbour is finite
  std::vector<char> filled;  // 1: filled, out of the statistics
  std::vector<float> lum;    // luminance of the pixel clamped at 0; -1: still missing
};

// Non-finite pixels are missing data: out of the statistics, and filled with the mean of
// their finite neighbours for the blobs (a hole in a light would move its centroid).
Pixels fill_missing(const Image& im) {
  Pixels p;
  const int w = im.width, h = im.height;
  const std::size_t n = im.pixels.size();
  p.w = w;
  p.h = h;
  p.omega.resize(h);
  for (int y = 0; y < h; ++y)
    p.omega[y] = latlong_pixel_solid_angle(y, w, h);
  p.px.assign(im.pixels.begin(), im.pixels.end());
  p.filled.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) {
    if (is_finite(im.pixels[i])) continue;
    Rgb sum(0.0f);
    int count = 0;
    for_each_neighbour(static_cast<int>(i) % w, static_cast<int>(i) / w, w, h, [&](int j) {
      if (is_finite(im.pixels[j])) {
        sum += glm::max(im.pixels[j], Rgb(0.0f));
        ++count;
      }
    });
    if (count > 0) {
      p.px[i] = sum / static_cast<float>(count);
      p.filled[i] = 1;
    }
  }
  return p;
}

// Sets p.lum and the background statistics of the measured pixels; returns the brightest
// measured luminance (0, stats left as they are, when no pixel is measured).
float background(Pixels& p, const SlfOptions& o, ProbeStats& stats) {
  const std::size_t n = p.px.size();
  p.lum.assign(n, -1.0f);
  std::vector<std::pair<float, float>> ql, qr, qg, qb;
  ql.reserve(n);
  float max_lum = 0.0f;
  for (std::size_t i = 0; i < n; ++i) {
    const Rgb& c = p.px[i];
    if (!is_finite(c)) continue;
    const Rgb cp = glm::max(c, Rgb(0.0f));
    p.lum[i] = luminance(cp);
    if (p.filled[i]) continue;
    const float om = p.omega[i / p.w];
    ql.emplace_back(p.lum[i], om);
    qr.emplace_back(cp.r, om);
    qg.emplace_back(cp.g, om);
    qb.emplace_back(cp.b, om);
    max_lum = std::max(max_lum, p.lum[i]);
  }
  if (ql.empty()) return 0.0f;
  stats.bg_luminance = weighted_quantile(ql, 0.5);
  stats.bg =
      Rgb(weighted_quantile(qr, 0.5), weighted_quantile(qg, 0.5), weighted_quantile(qb, 0.5));
  stats.threshold =
      std::max({o.median_factor * stats.bg_luminance, o.max_fraction * max_lum, o.min_radiance});
  return max_lum;
}

// The 8-connected components of the mask, each a list of pixel indices in scan order.
std::vector<std::vector<int>> components(const std::vector<char>& mask, int w, int h) {
  const std::size_t n = mask.size();
  UnionFind uf(n);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const int i = y * w + x;
      if (!mask[i]) continue;
      for_each_neighbour(x, y, w, h, [&](int j) {
        if (mask[j]) uf.unite(i, j);
      });
    }
  }
  std::vector<std::vector<int>> comps;
  std::vector<int> comp_of(n, -1);
  for (std::size_t i = 0; i < n; ++i) {
    if (!mask[i]) continue;
    const int r = uf.find(static_cast<int>(i));
    if (comp_of[r] < 0) {
      comp_of[r] = static_cast<int>(comps.size());
      comps.emplace_back();
    }
    comps[comp_of[r]].push_back(static_cast<int>(i));
  }
  return comps;
}

struct BlobLevels {
  int peak = 0;        // pixel index
  float ref_l = 0.0f;  // the emitter's luminance: the core's when resolved, else the peak's
};

// Peak, resolved or not, mean and core radiance of a component.
BlobLevels measure_radiance(const Pixels& p, const std::vector<int>& comp, const SlfOptions& o,
                            LightBlob& b) {
  const int w = p.w, h = p.h;
  const std::vector<float>& lum = p.lum;
  b.pixels = static_cast<int>(comp.size());
  int peak = comp.front();
  for (int i : comp) {
    if (lum[i] > lum[peak]) peak = i;
  }
  const float peak_l = lum[peak];
  b.peak = glm::max(p.px[peak], Rgb(0.0f));
  // Resolved: a pixel whose whole neighbourhood is near the peak, i.e. fully covered.
  const float core_l = o.resolved_fraction * peak_l;
  for (int i : comp) {
    if (b.resolved || lum[i] < core_l) continue;
    bool all = true;
    for_each_neighbour(i % w, i / w, w, h, [&](int j) { all = all && lum[j] >= core_l; });
    b.resolved = all;
  }
  Rgb sum_l(0.0f);
  double core_om = 0.0;
  Rgb core_sum(0.0f);
  for (int i : comp) {
    const float om = p.omega[i / w];
    const Rgb c = glm::max(p.px[i], Rgb(0.0f));
    b.solid_angle += om;
    sum_l += c * om;
    if (b.resolved && lum[i] >= core_l) {
      core_sum += c * om;
      core_om += om;
    }
  }
  b.mean_radiance = b.solid_angle > 0.0f ? sum_l / b.solid_angle : Rgb(0.0f);
  if (b.resolved && core_om > 0.0) b.core_radiance = core_sum / static_cast<float>(core_om);
  return {peak, b.resolved ? luminance(b.core_radiance) : peak_l};
}

// The component and the ring of unmasked pixels around it, which holds the rest of a partly
// covered emitter. ring_stamp marks the pixels already taken for component `ci`.
std::vector<int> with_ring(const Pixels& p, const std::vector<int>& comp, int ci,
                           const std::vector<char>& mask, std::vector<int>& ring_stamp) {
  std::vector<int> pixels = comp;
  for (int i : comp) {
    for_each_neighbour(i % p.w, i / p.w, p.w, p.h, [&](int j) {
      if (!mask[j] && p.lum[j] >= 0.0f && ring_stamp[j] != ci) {
        ring_stamp[j] = ci;
        pixels.push_back(j);
      }
    });
  }
  return pixels;
}

// Flux, coverage-weighted samples, centroid direction and effective solid angle.
void measure_coverage(const Pixels& p, const std::vector<int>& pixels, const BlobLevels& lv,
                      const ProbeStats& stats, const LightProbe& probe, const SlfOptions& o,
                      LightBlob& b) {
  const int w = p.w;
  const Rgb bg = stats.bg;
  const float bg_l = stats.bg_luminance;
  const float ref_l = lv.ref_l;
  // A pixel a fraction c of which the emitter covers reads c·L + (1 - c)·background: remove
  // the background's share only, so a fully covered pixel keeps its whole radiance.
  const float span = ref_l - bg_l;
  dvec3 centroid(0.0);
  for (int i : pixels) {
    const int x = i % w, y = i / w;
    const float om = p.omega[y];
    const float cov = span > 0.0f ? std::clamp((p.lum[i] - bg_l) / span, 0.0f, 1.0f) : 1.0f;
    if (!(cov > 0.0f)) continue;
    const Rgb e = glm::max(glm::max(p.px[i], Rgb(0.0f)) - (1.0f - cov) * bg, Rgb(0.0f));
    const Vec3 d = probe.pixel_direction(x, y);
    b.flux += e * om;
    // Resolved: the core radiance makes cov the covered fraction. Unresolved: the peak pixel
    // is itself partly covered, and saturating weights keep a radiance gradient across the
    // emitter (a spot seen in its cone's fading edge) from dragging the centroid.
    const float area_w =
        b.resolved ? cov
                   : std::min(1.0f, luminance(e) / std::max(o.centroid_saturation * ref_l, 1e-30f));
    centroid += dvec3(d) * static_cast<double>(area_w * om);
    b.samples.push_back({d, om, cov});
  }
  const double clen = glm::length(centroid);
  b.direction = clen > 0.0 && std::isfinite(clen) ? Vec3(centroid / clen)
                                                  : probe.pixel_direction(lv.peak % w, lv.peak / w);
  b.direction = glm::normalize(b.direction);
  b.effective_solid_angle = ref_l > 0.0f ? luminance(b.flux) / ref_l : 0.0f;
}

// A resolved blob's aspect: its extents in the image plane tangent at the centroid (gnomonic
// projection).
void measure_extent(LightBlob& b) {
  const Onb f = Onb::from_normal(b.direction);
  double sw = 0.0;
  dvec2 m(0.0);
  dmat2 s(0.0);
  for (const BlobPixel& p : b.samples) {
    const float dn = glm::dot(p.direction, b.direction);
    if (dn < 0.1f) continue;
    const dvec2 q(glm::dot(p.direction, f.s) / dn, glm::dot(p.direction, f.t) / dn);
    const double wt = static_cast<double>(p.coverage) * p.solid_angle;
    sw += wt;
    m += wt * q;
    s += wt * glm::outerProduct(q, q);
  }
  if (sw > 0.0) {
    m /= sw;
    const Eigen2 e = eigen2(s / sw - glm::outerProduct(m, m));
    if (e.minor > 0.0) b.aspect = static_cast<float>(std::sqrt(e.major / e.minor));
  }
}

}  // namespace

Detection detect(const LightProbe& probe, const SlfOptions& o, int probe_index) {
  validate_image(probe, "detect_light_blobs: probe " + std::to_string(probe.id));
  if (!finite_mat(probe.orientation)) {
    throw std::invalid_argument("detect_light_blobs: probe " + std::to_string(probe.id) +
                                ": non-finite orientation");
  }
  Pixels p = fill_missing(probe.image);
  Detection out;
  const float max_lum = background(p, o, out.stats);
  const float thr = out.stats.threshold;
  if (!(max_lum > thr)) return out;

  std::vector<char> mask(p.px.size(), 0);
  for (std::size_t i = 0; i < mask.size(); ++i)
    mask[i] = p.lum[i] > thr;
  const std::vector<std::vector<int>> comps = components(mask, p.w, p.h);
  std::vector<int> ring_stamp(mask.size(), -1);
  for (std::size_t ci = 0; ci < comps.size(); ++ci) {
    const std::vector<int>& comp = comps[ci];
    if (static_cast<int>(comp.size()) < o.min_blob_pixels) continue;
    LightBlob b;
    b.probe = probe_index;
    const BlobLevels levels = measure_radiance(p, comp, o, b);
    const std::vector<int> pixels = with_ring(p, comp, static_cast<int>(ci), mask, ring_stamp);
    measure_coverage(p, pixels, levels, out.stats, probe, o, b);
    if (b.resolved) measure_extent(b);
    out.blobs.push_back(std::move(b));
  }
  std::sort(out.blobs.begin(), out.blobs.end(), [](const LightBlob& a, const LightBlob& c) {
    return luminance(a.flux) > luminance(c.flux);
  });
  return out;
}

ProbeBlobs detect_all(std::span<const LightProbe> probes, const SlfOptions& o) {
  float set_max = 0.0f;
  for (const LightProbe& p : probes) {
    for (const Rgb& c : p.image.pixels) {
      if (is_finite(c)) set_max = std::max(set_max, luminance(c));
    }
  }
  SlfOptions o_set = o;
  o_set.min_radiance = std::max(o.min_radiance, o.set_max_fraction * set_max);
  ProbeBlobs out;
  for (std::size_t k = 0; k < probes.size(); ++k) {
    if (!is_finite(probes[k].position)) {
      throw std::invalid_argument("extract_lights: probe " + std::to_string(k) +
                                  ": non-finite position");
    }
    Detection det = detect(probes[k], o_set, static_cast<int>(k));
    out.stats.push_back(det.stats);
    for (LightBlob& b : det.blobs)
      out.blobs.push_back(std::move(b));
  }
  return out;
}

}  // namespace tilf::ilf::slf
