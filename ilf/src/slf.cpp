#include <tilf/ilf/slf.hpp>
#include <tilf/render/onb.hpp>
#include <tilf/render/render_scene.hpp>

#include <glm/mat2x2.hpp>
#include <glm/mat3x3.hpp>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>
#include <utility>

namespace tilf::ilf {
namespace {

using glm::dmat2;
using glm::dmat3;
using glm::dvec2;
using glm::dvec3;

constexpr float kInf = INFINITY;

// ---------------------------------------------------------------------------------------------
// Validation

void validate(const SlfOptions& o) {
  const auto bad = [](const std::string& what) {
    throw std::invalid_argument("SlfOptions: " + what);
  };
  if (!(o.median_factor >= 0.0f) || !std::isfinite(o.median_factor)) bad("median_factor < 0");
  if (!(o.max_fraction >= 0.0f && o.max_fraction <= 1.0f)) bad("max_fraction not in [0, 1]");
  if (!(o.min_radiance >= 0.0f) || !std::isfinite(o.min_radiance)) bad("min_radiance < 0");
  if (o.min_blob_pixels < 1) bad("min_blob_pixels < 1");
  const float assoc = o.association_distance + o.association_angle + o.association_pixels;
  if (!(o.association_distance >= 0.0f) || !(o.association_angle >= 0.0f) ||
      !(o.association_pixels >= 0.0f) || !(assoc > 0.0f) || !std::isfinite(assoc)) {
    bad("association_distance, _angle and _pixels must be >= 0, not all 0");
  }
  if (!(o.centroid_saturation > 0.0f && o.centroid_saturation <= 1.0f)) {
    bad("centroid_saturation not in (0, 1]");
  }
  if (o.refine_iterations < 0) bad("refine_iterations < 0");
  if (!(o.min_ray_angle > 0.0f && o.min_ray_angle < 0.5f * kPi)) {
    bad("min_ray_angle not in (0, pi/2)");
  }
  if (!(o.min_ray_angle_pixels >= 0.0f) || !std::isfinite(o.min_ray_angle_pixels)) {
    bad("min_ray_angle_pixels < 0");
  }
  if (!(o.resolved_fraction > 0.0f && o.resolved_fraction <= 1.0f)) {
    bad("resolved_fraction not in (0, 1]");
  }
  if (!(o.rect_min_aspect >= 1.0f) || !std::isfinite(o.rect_min_aspect)) bad("rect_min_aspect < 1");
  if (!(o.rect_normal_tolerance > 0.0f)) bad("rect_normal_tolerance <= 0");
}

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

// ---------------------------------------------------------------------------------------------
// Small linear algebra (glm has no symmetric eigensolver)

// Smallest eigenvalue of a symmetric 3x3 matrix (closed form, Smith 1961).
double smallest_eigenvalue(const dmat3& a) {
  const double p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
  const double q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
  const double p2 = (a[0][0] - q) * (a[0][0] - q) + (a[1][1] - q) * (a[1][1] - q) +
                    (a[2][2] - q) * (a[2][2] - q) + 2.0 * p1;
  const double p = std::sqrt(p2 / 6.0);
  if (!(p > 1e-300)) return q;
  const dmat3 b = (a - q * dmat3(1.0)) * (1.0 / p);
  const double r = std::clamp(glm::determinant(b) / 2.0, -1.0, 1.0);
  const double phi = std::acos(r) / 3.0;
  return q + 2.0 * p * std::cos(phi + 2.0 * std::numbers::pi / 3.0);
}

struct Eigen2 {
  double major = 0.0, minor = 0.0;
  dvec2 major_axis{1.0, 0.0};
};

Eigen2 eigen2(const dmat2& c) {
  const double a = c[0][0], b = c[0][1], d = c[1][1];
  const double tr = 0.5 * (a + d);
  const double disc = std::sqrt(std::max(0.0, 0.25 * (a - d) * (a - d) + b * b));
  Eigen2 e;
  e.major = tr + disc;
  e.minor = tr - disc;
  // Eigenvector of the major eigenvalue; the larger-magnitude formula stays well conditioned.
  dvec2 v = std::abs(a - e.minor) >= std::abs(d - e.minor) ? dvec2(a - e.minor, b)
                                                           : dvec2(b, d - e.minor);
  const double len = glm::length(v);
  e.major_axis = len > 1e-300 ? v / len : dvec2(1.0, 0.0);
  return e;
}

// ---------------------------------------------------------------------------------------------
// Blob detection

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

struct ProbeStats {
  float threshold = kInf;
  float bg_luminance = 0.0f;
  Rgb bg{0.0f};
};

struct Detection {
  std::vector<LightBlob> blobs;
  ProbeStats stats;
};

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

Detection detect(const LightProbe& probe, const SlfOptions& o, int probe_index) {
  validate_image(probe, "detect_light_blobs: probe " + std::to_string(probe.id));
  if (!finite_mat(probe.orientation)) {
    throw std::invalid_argument("detect_light_blobs: probe " + std::to_string(probe.id) +
                                ": non-finite orientation");
  }
  const Image& im = probe.image;
  const int w = im.width, h = im.height;
  const std::size_t n = im.pixels.size();
  std::vector<float> omega(h);
  for (int y = 0; y < h; ++y)
    omega[y] = latlong_pixel_solid_angle(y, w, h);

  // Non-finite pixels are missing data: out of the statistics, and filled with the mean of
  // their finite neighbours for the blobs (a hole in a light would move its centroid).
  std::vector<Rgb> px(im.pixels.begin(), im.pixels.end());
  std::vector<char> filled(n, 0);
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
      px[i] = sum / static_cast<float>(count);
      filled[i] = 1;
    }
  }
  std::vector<float> lum(n, -1.0f);
  std::vector<std::pair<float, float>> ql, qr, qg, qb;
  ql.reserve(n);
  float max_lum = 0.0f;
  for (std::size_t i = 0; i < n; ++i) {
    const Rgb& c = px[i];
    if (!is_finite(c)) continue;
    const Rgb cp = glm::max(c, Rgb(0.0f));
    lum[i] = luminance(cp);
    if (filled[i]) continue;
    const float om = omega[i / w];
    ql.emplace_back(lum[i], om);
    qr.emplace_back(cp.r, om);
    qg.emplace_back(cp.g, om);
    qb.emplace_back(cp.b, om);
    max_lum = std::max(max_lum, lum[i]);
  }
  Detection out;
  if (ql.empty()) return out;
  out.stats.bg_luminance = weighted_quantile(ql, 0.5);
  out.stats.bg =
      Rgb(weighted_quantile(qr, 0.5), weighted_quantile(qg, 0.5), weighted_quantile(qb, 0.5));
  out.stats.threshold = std::max(
      {o.median_factor * out.stats.bg_luminance, o.max_fraction * max_lum, o.min_radiance});
  const float thr = out.stats.threshold;
  if (!(max_lum > thr)) return out;

  std::vector<char> mask(n, 0);
  for (std::size_t i = 0; i < n; ++i)
    mask[i] = lum[i] > thr;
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
  {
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
  }

  const Rgb bg = out.stats.bg;
  const float bg_l = out.stats.bg_luminance;
  std::vector<int> ring_stamp(n, -1);
  for (std::size_t ci = 0; ci < comps.size(); ++ci) {
    const std::vector<int>& comp = comps[ci];
    if (static_cast<int>(comp.size()) < o.min_blob_pixels) continue;
    LightBlob b;
    b.probe = probe_index;
    b.pixels = static_cast<int>(comp.size());
    int peak = comp.front();
    for (int i : comp) {
      if (lum[i] > lum[peak]) peak = i;
    }
    const float peak_l = lum[peak];
    b.peak = glm::max(px[peak], Rgb(0.0f));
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
      const float om = omega[i / w];
      const Rgb c = glm::max(px[i], Rgb(0.0f));
      b.solid_angle += om;
      sum_l += c * om;
      if (b.resolved && lum[i] >= core_l) {
        core_sum += c * om;
        core_om += om;
      }
    }
    b.mean_radiance = b.solid_angle > 0.0f ? sum_l / b.solid_angle : Rgb(0.0f);
    if (b.resolved && core_om > 0.0) b.core_radiance = core_sum / static_cast<float>(core_om);
    const float ref_l = b.resolved ? luminance(b.core_radiance) : peak_l;

    // The ring of unmasked pixels around the blob holds the rest of a partly covered emitter.
    std::vector<int> pixels = comp;
    for (int i : comp) {
      for_each_neighbour(i % w, i / w, w, h, [&](int j) {
        if (!mask[j] && lum[j] >= 0.0f && ring_stamp[j] != static_cast<int>(ci)) {
          ring_stamp[j] = static_cast<int>(ci);
          pixels.push_back(j);
        }
      });
    }
    // A pixel a fraction c of which the emitter covers reads c·L + (1 - c)·background: remove
    // the background's share only, so a fully covered pixel keeps its whole radiance.
    const float span = ref_l - bg_l;
    dvec3 centroid(0.0);
    for (int i : pixels) {
      const int x = i % w, y = i / w;
      const float om = omega[y];
      const float cov = span > 0.0f ? std::clamp((lum[i] - bg_l) / span, 0.0f, 1.0f) : 1.0f;
      if (!(cov > 0.0f)) continue;
      const Rgb e = glm::max(glm::max(px[i], Rgb(0.0f)) - (1.0f - cov) * bg, Rgb(0.0f));
      const Vec3 d = probe.pixel_direction(x, y);
      b.flux += e * om;
      // Resolved: the core radiance makes cov the covered fraction. Unresolved: the peak pixel
      // is itself partly covered, and saturating weights keep a radiance gradient across the
      // emitter (a spot seen in its cone's fading edge) from dragging the centroid.
      const float area_w =
          b.resolved
              ? cov
              : std::min(1.0f, luminance(e) / std::max(o.centroid_saturation * ref_l, 1e-30f));
      centroid += dvec3(d) * static_cast<double>(area_w * om);
      b.samples.push_back({d, om, cov});
    }
    const double clen = glm::length(centroid);
    b.direction = clen > 0.0 && std::isfinite(clen) ? Vec3(centroid / clen)
                                                    : probe.pixel_direction(peak % w, peak / w);
    b.direction = glm::normalize(b.direction);
    b.effective_solid_angle = ref_l > 0.0f ? luminance(b.flux) / ref_l : 0.0f;
    if (b.resolved) {
      // Extents in the image plane tangent at the centroid (gnomonic projection).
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
    out.blobs.push_back(std::move(b));
  }
  std::sort(out.blobs.begin(), out.blobs.end(), [](const LightBlob& a, const LightBlob& c) {
    return luminance(a.flux) > luminance(c.flux);
  });
  return out;
}

// ---------------------------------------------------------------------------------------------
// Rays

float ray_distance(const Vec3& x, const Vec3& o, const Vec3& d) {
  const Vec3 v = x - o;
  const float t = glm::dot(v, d);
  if (!(t > 0.0f)) return kInf;  // behind the probe: not a ray to this point
  return glm::length(v - t * d);
}

// Least squares with angular weights (1 / distance², from a first unweighted pass): each
// probe's error is angular, so a far probe's ray may miss by more metres than a near one's.
std::optional<RayTriangulation> triangulate_angular(std::span<const Vec3> origins,
                                                    std::span<const Vec3> dirs, float min_angle) {
  auto t = try_triangulate_rays(origins, dirs, min_angle);
  if (!t) return t;
  std::vector<float> w(origins.size());
  for (std::size_t i = 0; i < origins.size(); ++i) {
    const float d2 = glm::dot(t->point - origins[i], t->point - origins[i]);
    w[i] = 1.0f / std::max(d2, 1e-4f);
  }
  auto t2 = try_triangulate_rays(origins, dirs, min_angle, w);
  if (!t2) return t;
  for (std::size_t i = 0; i < origins.size(); ++i) {
    if (!(glm::dot(t2->point - origins[i], dirs[i]) > 0.0f)) return std::nullopt;
  }
  return t2;
}

// ---------------------------------------------------------------------------------------------
// Fitting

struct Obs {
  const LightBlob* blob;
  Vec3 probe;
};

// Moments on a candidate emitter plane (centre x, unit normal n facing the probes) of each
// probe's blob back-projected onto it. For the true plane every probe sees the same shape, so
// the spread of the moments across probes measures how wrong n is.
struct PlaneFit {
  bool ok = false;
  double cost = 1e300;
  double area = 0.0;  // m²
  dvec2 mean{0.0};    // in-plane offset of the emitter's centre from x
  dmat2 cov{0.0};
  Vec3 e1{0.0f}, e2{0.0f};
  std::vector<std::pair<std::size_t, dvec2>> probe_means;  // (index into obs, in-plane mean)
};

PlaneFit plane_fit(std::span<const Obs> obs, const Vec3& x, const Vec3& n) {
  PlaneFit pf;
  const Onb f = Onb::from_normal(n);
  pf.e1 = f.s;
  pf.e2 = f.t;
  std::vector<double> areas;
  std::vector<dvec2> means;
  std::vector<dmat2> covs;
  double missed = 0.0, total = 0.0;
  for (const Obs& ob : obs) {
    double a = 0.0;
    dvec2 s1(0.0);
    dmat2 s2(0.0);
    const double h = glm::dot(n, x - ob.probe);  // < 0: the probe is on the front side
    for (const BlobPixel& p : ob.blob->samples) {
      const double wt = static_cast<double>(p.coverage) * p.solid_angle;
      total += wt;
      const double nd = glm::dot(n, p.direction);
      if (!(nd < -0.05) || !(h < 0.0)) {
        missed += wt;  // grazing or from behind: this plane cannot hold the pixel
        continue;
      }
      const double t = h / nd;
      const dvec3 hit = dvec3(ob.probe) + t * dvec3(p.direction) - dvec3(x);
      const dvec2 q(glm::dot(hit, dvec3(f.s)), glm::dot(hit, dvec3(f.t)));
      const double da = wt * t * t / -nd;
      a += da;
      s1 += da * q;
      s2 += da * glm::outerProduct(q, q);
    }
    if (!(a > 0.0)) continue;
    const dvec2 m = s1 / a;
    pf.probe_means.emplace_back(static_cast<std::size_t>(&ob - obs.data()), m);
    areas.push_back(a);
    means.push_back(m);
    covs.push_back(s2 / a - glm::outerProduct(m, m));
  }
  const std::size_t k = areas.size();
  if (k < 2 || !(total > 0.0)) return pf;
  dmat2 cbar(0.0);
  dvec2 mbar(0.0);
  double abar = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    cbar += covs[i] * (1.0 / k);
    mbar += means[i] / static_cast<double>(k);
    abar += areas[i] / k;
  }
  const auto frob2 = [](const dmat2& m) {
    return m[0][0] * m[0][0] + m[0][1] * m[0][1] + m[1][0] * m[1][0] + m[1][1] * m[1][1];
  };
  const double norm = frob2(cbar);
  const double tr = cbar[0][0] + cbar[1][1];
  if (!(norm > 0.0) || !(tr > 0.0)) return pf;
  double cost = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    const dvec2 dm = means[i] - mbar;
    cost += frob2(covs[i] - cbar) / norm + glm::dot(dm, dm) / tr;
  }
  pf.cost = cost / k + 10.0 * missed / total;
  pf.area = abar;
  pf.mean = mbar;
  pf.cov = cbar;
  pf.ok = std::isfinite(pf.cost);
  return pf;
}

// Unit vectors spread evenly over the sphere (Fibonacci lattice).
std::vector<Vec3> sphere_directions(int count) {
  std::vector<Vec3> out;
  out.reserve(count);
  const float golden = kPi * (3.0f - std::sqrt(5.0f));
  for (int i = 0; i < count; ++i) {
    const float z = 1.0f - (2.0f * i + 1.0f) / count;
    const float r = std::sqrt(std::max(0.0f, 1.0f - z * z));
    out.emplace_back(r * std::cos(golden * i), r * std::sin(golden * i), z);
  }
  return out;
}

struct NormalSearch {
  bool ok = false;
  Vec3 normal{0.0f};
  float uncertainty = kPi;  // rad
  PlaneFit fit;
};

// The emitter plane's normal: a coarse search over the directions facing every probe that sees
// the light, then local refinement. Its uncertainty is the widest angle to a coarse candidate
// whose cost is within twice the best: a narrow baseline leaves a broad, flat minimum.
NormalSearch search_normal(std::span<const Obs> obs, const Vec3& x) {
  NormalSearch ns;
  const std::vector<Vec3> dirs = sphere_directions(2000);
  std::vector<std::pair<double, Vec3>> scored;
  for (const Vec3& n : dirs) {
    bool faces_all = true;
    for (const Obs& ob : obs)
      faces_all = faces_all && glm::dot(n, glm::normalize(ob.probe - x)) > 0.05f;
    if (!faces_all) continue;
    const PlaneFit pf = plane_fit(obs, x, n);
    if (pf.ok) scored.emplace_back(pf.cost, n);
  }
  if (scored.empty()) return ns;
  const auto best = std::min_element(
      scored.begin(), scored.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
  Vec3 n = best->second;
  PlaneFit bf = plane_fit(obs, x, n);
  for (float step : {glm::radians(2.0f), glm::radians(0.7f), glm::radians(0.25f)}) {
    for (bool improved = true; improved;) {
      improved = false;
      const Onb f = Onb::from_normal(n);
      for (const Vec2 dd : {Vec2(1, 0), Vec2(-1, 0), Vec2(0, 1), Vec2(0, -1)}) {
        const Vec3 c = glm::normalize(n + step * (dd.x * f.s + dd.y * f.t));
        const PlaneFit pf = plane_fit(obs, x, c);
        if (pf.ok && pf.cost < bf.cost) {
          bf = pf;
          n = c;
          improved = true;
        }
      }
    }
  }
  float spread = 0.0f;
  for (const auto& [cost, c] : scored) {
    if (cost <= 2.0 * bf.cost + 1e-12) {
      spread = std::max(spread, std::acos(std::clamp(glm::dot(c, n), -1.0f, 1.0f)));
    }
  }
  ns.ok = true;
  ns.normal = n;
  ns.uncertainty = spread;
  ns.fit = bf;
  return ns;
}

// Centre of a planar emitter: the rays through each probe's back-projected area centroid. For
// the true plane those centroids coincide, whereas the solid-angle centroid of a large emitter
// seen obliquely leans towards its nearer part (nearer area subtends more solid angle).
Vec3 planar_centre(std::span<const Obs> obs, Vec3 x, const Vec3& n, float min_angle) {
  for (int it = 0; it < 4; ++it) {
    const PlaneFit pf = plane_fit(obs, x, n);
    if (!pf.ok) break;
    std::vector<Vec3> os, ds;
    for (const auto& [i, m] : pf.probe_means) {
      const Vec3 c = x + static_cast<float>(m.x) * pf.e1 + static_cast<float>(m.y) * pf.e2;
      os.push_back(obs[i].probe);
      ds.push_back(glm::normalize(c - obs[i].probe));
    }
    const auto t = triangulate_angular(os, ds, min_angle);
    if (!t) break;
    x = t->point;
  }
  return x;
}

// Width, height and tangent of a rectangle from its plane moments: the area is measured
// directly; the aspect comes from the second moments (a uniform w × h rectangle has variances
// w²/12 and h²/12 along its edges).
void rect_size_from(const PlaneFit& pf, Light& m, const Vec3* fixed_tangent) {
  const Eigen2 e = eigen2(pf.cov);
  Vec3 t;
  double vt, vb;
  if (fixed_tangent != nullptr) {
    t = *fixed_tangent;
    const dvec2 tt(glm::dot(t, pf.e1), glm::dot(t, pf.e2));
    const dvec2 tb(-tt.y, tt.x);
    vt = glm::dot(tt, pf.cov * tt);
    vb = glm::dot(tb, pf.cov * tb);
  } else {
    t = glm::normalize(static_cast<float>(e.major_axis.x) * pf.e1 +
                       static_cast<float>(e.major_axis.y) * pf.e2);
    vt = e.major;
    vb = e.minor;
  }
  const double aspect = vb > 0.0 && vt > 0.0 ? std::sqrt(vt / vb) : 1.0;
  const double w = std::sqrt(pf.area * aspect);
  if (!(w > 0.0) || !std::isfinite(w)) return;
  m.width = static_cast<float>(w);
  m.height = static_cast<float>(pf.area / w);
  // Keep the tangent exactly perpendicular to the normal (Light's convention).
  m.tangent = glm::normalize(t - glm::dot(t, m.direction) * m.direction);
}

// Emission that reproduces what each probe saw under the model's type, orientation and
// profile: probe k saw L·Ω = flux_k, i.e. an intensity J_k = flux_k · d_k² towards it.
std::optional<Rgb> fit_emission(const Light& m, std::span<const Obs> obs) {
  Rgb sum_j(0.0f);
  double sum_g = 0.0, scale = 0.0;
  for (const Obs& ob : obs) {
    const Vec3 v = ob.probe - m.position;
    const float d2 = glm::dot(v, v);
    if (!(d2 > 0.0f)) continue;
    const Vec3 u = v / std::sqrt(d2);
    double g = 1.0;  // point: a sphere's projected area is the same from everywhere
    const float c = glm::dot(u, m.direction);
    if (m.type == LightType::Spot) g = std::max(c, 0.0f) * spot_profile(m, c);
    if (m.type == LightType::Rect) {
      g = (c > 0.0f || m.two_sided) ? std::abs(c) * m.width * m.height : 0.0;
    }
    sum_j += ob.blob->flux * d2;
    sum_g += g;
    scale += m.type == LightType::Rect ? m.width * m.height : 1.0;
  }
  // The model says the probes could barely have seen it: the ratio would be noise.
  if (!(sum_g > 1e-3 * scale) || !(scale > 0.0)) return std::nullopt;
  const Rgb e = sum_j / static_cast<float>(sum_g);
  if (!is_finite(e)) return std::nullopt;
  return e;
}

// Approximate centre of the smallest spherical cap holding the unit vectors u (Bădoiu-Clarkson
// iteration: step towards the farthest point by a shrinking fraction).
Vec3 enclosing_cap_centre(std::span<const Vec3> u, Vec3 c) {
  if (u.empty()) return c;
  for (int i = 1; i <= 400; ++i) {
    const Vec3* far = &u[0];
    for (const Vec3& v : u) {
      if (glm::dot(v, c) < glm::dot(*far, c)) far = &v;
    }
    const Vec3 next = c + (*far - c) / static_cast<float>(i + 1);
    if (!(glm::length(next) > 1e-6f)) break;
    c = glm::normalize(next);
  }
  return c;
}

float median(std::vector<float> v) {
  if (v.empty()) return 0.0f;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

float angle_between(const Vec3& a, const Vec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0f, 1.0f));
}

// Brightest luminance that probe p records within `radius` of direction d (scene frame).
float max_luminance_near(const LightProbe& p, const Vec3& d, float radius) {
  const Vec3 local = glm::transpose(p.orientation) * d;
  const Vec2 uv = latlong_uv(local);
  const int w = p.image.width, h = p.image.height;
  const float theta = uv.y * kPi;
  const int y0 = std::clamp(static_cast<int>(std::floor((theta - radius) / kPi * h)), 0, h - 1);
  const int y1 = std::clamp(static_cast<int>(std::floor((theta + radius) / kPi * h)), 0, h - 1);
  const float cr = std::cos(radius);
  float best = 0.0f;
  for (int y = y0; y <= y1; ++y) {
    for (int x = 0; x < w; ++x) {
      const Vec3 pd = latlong_direction(Vec2((x + 0.5f) / w, (y + 0.5f) / h));
      if (glm::dot(pd, local) < cr) continue;
      const Rgb& c = p.image.at(x, y);
      if (is_finite(c)) best = std::max(best, luminance(glm::max(c, Rgb(0.0f))));
    }
  }
  return best;
}

std::string num(float v, int prec = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*g", prec, static_cast<double>(v));
  return b;
}

std::vector<Obs> observations(const FittedLight& f) {
  std::vector<Obs> obs;
  for (std::size_t i = 0; i < f.blobs.size() && i < f.probe_positions.size(); ++i)
    obs.push_back({&f.blobs[i], f.probe_positions[i]});
  return obs;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

std::vector<LightBlob> detect_light_blobs(const LightProbe& probe, const SlfOptions& options) {
  validate(options);
  return detect(probe, options, probe.id).blobs;
}

std::optional<RayTriangulation> try_triangulate_rays(std::span<const Vec3> origins,
                                                     std::span<const Vec3> dirs,
                                                     float min_ray_angle,
                                                     std::span<const float> weights) {
  if (origins.size() != dirs.size() || (!weights.empty() && weights.size() != dirs.size())) {
    throw std::invalid_argument("triangulate_rays: " + std::to_string(origins.size()) +
                                " origins, " + std::to_string(dirs.size()) + " directions, " +
                                std::to_string(weights.size()) + " weights");
  }
  if (origins.size() < 2) return std::nullopt;
  dmat3 a(0.0);
  dvec3 b(0.0);
  double wsum = 0.0;
  std::vector<dvec3> unit(dirs.size());
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    if (!is_finite(origins[i]) || !is_finite(dirs[i])) return std::nullopt;
    const dvec3 d(dirs[i]);
    const double len = glm::length(d);
    if (!(len > 0.0)) return std::nullopt;
    unit[i] = d / len;
    const double wt = weights.empty() ? 1.0 : weights[i];
    if (!(wt >= 0.0) || !std::isfinite(wt)) return std::nullopt;
    // Distance² of x from the ray = |(I - d dᵀ)(x - o)|²; summing gives normal equations.
    const dmat3 p = dmat3(1.0) - glm::outerProduct(unit[i], unit[i]);
    a += wt * p;
    b += wt * (p * dvec3(origins[i]));
    wsum += wt;
  }
  if (!(wsum > 0.0)) return std::nullopt;
  // For two rays at angle θ the smallest eigenvalue of the mean projector is sin²(θ/2).
  const double s = std::sin(0.5 * static_cast<double>(min_ray_angle));
  if (!(smallest_eigenvalue(a / wsum) >= s * s)) return std::nullopt;
  const dvec3 x = glm::inverse(a) * b;
  double sq = 0.0;
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    const dvec3 v = x - dvec3(origins[i]);
    const dvec3 perp = v - glm::dot(v, unit[i]) * unit[i];
    sq += glm::dot(perp, perp);
  }
  RayTriangulation t;
  t.point = Vec3(x);
  t.rms = static_cast<float>(std::sqrt(sq / dirs.size()));
  if (!is_finite(t.point) || !std::isfinite(t.rms)) return std::nullopt;
  return t;
}

Vec3 triangulate_rays(std::span<const Vec3> origins, std::span<const Vec3> dirs) {
  if (origins.size() != dirs.size()) {
    throw std::invalid_argument("triangulate_rays: " + std::to_string(origins.size()) +
                                " origins but " + std::to_string(dirs.size()) + " directions");
  }
  if (origins.size() < 2) {
    throw std::invalid_argument("triangulate_rays: need at least 2 rays (got " +
                                std::to_string(origins.size()) + ")");
  }
  for (std::size_t i = 0; i < dirs.size(); ++i) {
    if (!is_finite(origins[i]) || !is_finite(dirs[i]) || !(glm::length(dirs[i]) > 0.0f)) {
      throw std::invalid_argument("triangulate_rays: ray " + std::to_string(i) +
                                  " is not finite or has a zero direction");
    }
  }
  const auto t = try_triangulate_rays(origins, dirs);
  if (!t) {
    throw std::invalid_argument(
        "triangulate_rays: rays nearly parallel (directions span < 0.5 deg): depth undetermined");
  }
  return t->point;
}

std::vector<FittedLight> extract_lights(std::span<const LightProbe> probes, const SlfOptions& o,
                                        SlfReport* report) {
  validate(o);
  if (probes.empty()) throw std::invalid_argument("extract_lights: no probes");
  SlfReport local_report;
  SlfReport& rep = report != nullptr ? *report : local_report;
  const auto say = [&](std::string m) { rep.messages.push_back(std::move(m)); };

  // 1. Blobs per probe, above a floor set by the brightest pixel of the whole set.
  float set_max = 0.0f;
  for (const LightProbe& p : probes) {
    for (const Rgb& c : p.image.pixels) {
      if (is_finite(c)) set_max = std::max(set_max, luminance(c));
    }
  }
  SlfOptions o_set = o;
  o_set.min_radiance = std::max(o.min_radiance, o.set_max_fraction * set_max);
  std::vector<LightBlob> blobs;
  std::vector<ProbeStats> stats;
  for (std::size_t k = 0; k < probes.size(); ++k) {
    if (!is_finite(probes[k].position)) {
      throw std::invalid_argument("extract_lights: probe " + std::to_string(k) +
                                  ": non-finite position");
    }
    Detection det = detect(probes[k], o_set, static_cast<int>(k));
    stats.push_back(det.stats);
    for (LightBlob& b : det.blobs)
      blobs.push_back(std::move(b));
  }
  // Rays spreading less than about a pixel cannot fix a depth: centroid errors are a fraction
  // of a pixel, so the triangulated depth would be mostly noise.
  float coarsest = 0.0f;
  for (const LightProbe& p : probes)
    coarsest = std::max(coarsest, kPi / static_cast<float>(p.image.height));
  const float min_angle =
      std::min(std::max(o.min_ray_angle, o.min_ray_angle_pixels * coarsest), 0.49f * kPi);
  const int nb = static_cast<int>(blobs.size());
  const auto origin = [&](int b) { return probes[blobs[b].probe].position; };
  const auto tol = [&](const Vec3& x, int b) {
    const float pixel = kPi / static_cast<float>(probes[blobs[b].probe].image.height);
    return o.association_distance +
           (o.association_angle + o.association_pixels * pixel) * glm::length(x - origin(b));
  };
  // Normalised miss distance of blob b's ray from x (> 1: does not support x).
  const auto miss = [&](const Vec3& x, int b) {
    return ray_distance(x, origin(b), blobs[b].direction) / tol(x, b);
  };

  // 2. Association. owner: light index, -1 free, -2 dropped.
  constexpr int kFree = -1, kDropped = -2;
  std::vector<int> owner(nb, kFree);
  std::vector<std::vector<int>> members;
  const auto triangulate_members = [&](const std::vector<int>& m) {
    std::vector<Vec3> os, ds;
    for (int b : m) {
      os.push_back(origin(b));
      ds.push_back(blobs[b].direction);
    }
    return triangulate_angular(os, ds, min_angle);
  };
  // The best free blob per probe (other than `fixed`'s probe) whose ray passes near x.
  const auto support = [&](const Vec3& x, int fixed, double& score) {
    std::vector<int> best(probes.size(), -1);
    std::vector<float> best_miss(probes.size(), 1.0f);
    for (int b = 0; b < nb; ++b) {
      if (owner[b] != kFree || blobs[b].probe == blobs[fixed].probe) continue;
      const float mb = miss(x, b);
      if (mb <= best_miss[blobs[b].probe]) {
        best_miss[blobs[b].probe] = mb;
        best[blobs[b].probe] = b;
      }
    }
    std::vector<int> s{fixed};
    score = miss(x, fixed);
    for (std::size_t k = 0; k < probes.size(); ++k) {
      if (best[k] >= 0) {
        s.push_back(best[k]);
        score += best_miss[k];
      }
    }
    return s;
  };
  // Greedy hypotheses: seed from the probe with the most free blobs (it sees the most lights),
  // pair each of its blobs with every other free blob, keep the best-supported point.
  for (;;) {
    std::vector<int> count(probes.size(), 0);
    for (int b = 0; b < nb; ++b)
      count[blobs[b].probe] += owner[b] == kFree;
    const int r = static_cast<int>(std::max_element(count.begin(), count.end()) - count.begin());
    if (count[r] == 0) break;
    std::vector<int> best_support;
    double best_score = 0.0;
    for (int b = 0; b < nb; ++b) {
      if (owner[b] != kFree || blobs[b].probe != r) continue;
      std::vector<int> b_support;
      double b_score = 0.0;
      for (int c = 0; c < nb; ++c) {
        if (owner[c] != kFree || blobs[c].probe == r) continue;
        const Vec3 os[2] = {origin(b), origin(c)};
        const Vec3 ds[2] = {blobs[b].direction, blobs[c].direction};
        const auto t = triangulate_angular(os, ds, min_angle);
        if (!t || miss(t->point, b) > 1.0f || miss(t->point, c) > 1.0f) continue;
        double score = 0.0;
        std::vector<int> s = support(t->point, b, score);
        // More probes first, then the tighter bundle (mean normalised miss).
        const bool better =
            s.size() > b_support.size() ||
            (s.size() == b_support.size() &&
             score / s.size() < b_score / std::max<std::size_t>(1, b_support.size()));
        if (better) {
          b_support = std::move(s);
          b_score = score;
        }
      }
      if (b_support.size() < 2) {
        owner[b] = kDropped;
        rep.dropped.push_back(blobs[b]);
        say("probe " + std::to_string(r) + ": blob towards (" + num(blobs[b].direction.x) + ", " +
            num(blobs[b].direction.y) + ", " + num(blobs[b].direction.z) +
            ") has no counterpart in another probe: a light seen once cannot be triangulated");
        continue;
      }
      const bool better =
          b_support.size() > best_support.size() ||
          (b_support.size() == best_support.size() &&
           b_score / b_support.size() < best_score / std::max<std::size_t>(1, best_support.size()));
      if (better) {
        best_support = std::move(b_support);
        best_score = b_score;
      }
    }
    if (best_support.empty()) continue;
    for (int b : best_support)
      owner[b] = static_cast<int>(members.size());
    members.push_back(std::move(best_support));
  }
  // Refinement: re-triangulate, give every blob to the light whose point its ray passes nearest
  // (one blob per probe and light), merge lights that converged, until nothing changes.
  std::vector<Vec3> points(members.size());
  std::vector<char> alive(members.size(), 1);
  for (int it = 0; it <= o.refine_iterations; ++it) {
    for (std::size_t j = 0; j < members.size(); ++j) {
      if (!alive[j]) continue;
      const auto t = triangulate_members(members[j]);
      if (!t) {
        alive[j] = 0;
        for (int b : members[j])
          owner[b] = kFree;
        members[j].clear();
        continue;
      }
      points[j] = t->point;
    }
    // Merge: two lights at (nearly) one point, seen by disjoint probe sets.
    for (std::size_t j = 0; j < members.size(); ++j) {
      for (std::size_t k = j + 1; k < members.size() && alive[j]; ++k) {
        if (!alive[k]) continue;
        bool disjoint = true;
        for (int a : members[j]) {
          for (int b : members[k])
            disjoint = disjoint && blobs[a].probe != blobs[b].probe;
        }
        if (!disjoint || glm::length(points[j] - points[k]) > tol(points[j], members[k][0])) {
          continue;
        }
        members[j].insert(members[j].end(), members[k].begin(), members[k].end());
        for (int b : members[k])
          owner[b] = static_cast<int>(j);
        members[k].clear();
        alive[k] = 0;
      }
    }
    if (it == o.refine_iterations) break;
    std::vector<int> next(nb, kFree);
    std::vector<float> next_miss(nb, kInf);
    for (int b = 0; b < nb; ++b) {
      if (owner[b] == kDropped) {
        next[b] = kDropped;
        continue;
      }
      for (std::size_t j = 0; j < members.size(); ++j) {
        if (!alive[j]) continue;
        const float mb = miss(points[j], b);
        if (mb <= 1.0f && mb < next_miss[b]) {
          next_miss[b] = mb;
          next[b] = static_cast<int>(j);
        }
      }
    }
    // One blob per probe and light: the nearest.
    for (int a = 0; a < nb; ++a) {
      for (int b = a + 1; b < nb; ++b) {
        if (next[a] < 0 || next[a] != next[b] || blobs[a].probe != blobs[b].probe) continue;
        (next_miss[a] <= next_miss[b] ? next[b] : next[a]) = kFree;
      }
    }
    const bool changed = next != owner;
    owner = next;
    for (auto& m : members)
      m.clear();
    for (int b = 0; b < nb; ++b) {
      if (owner[b] >= 0) members[owner[b]].push_back(b);
    }
    for (std::size_t j = 0; j < members.size(); ++j) {
      if (members[j].size() < 2) alive[j] = 0;
      if (!alive[j]) {
        for (int b : members[j])
          owner[b] = kFree;
        members[j].clear();
      }
    }
    if (!changed) break;
  }
  for (int b = 0; b < nb; ++b) {
    if (owner[b] != kFree) continue;
    owner[b] = kDropped;
    rep.dropped.push_back(blobs[b]);
    say("probe " + std::to_string(blobs[b].probe) +
        ": blob left without a light after refinement (no other probe's ray agrees)");
  }

  // 3. Fit each light.
  std::vector<FittedLight> fits;
  for (std::size_t j = 0; j < members.size(); ++j) {
    if (!alive[j] || members[j].size() < 2) continue;
    std::vector<int> m = members[j];
    std::sort(m.begin(), m.end(), [&](int a, int b) { return blobs[a].probe < blobs[b].probe; });
    const auto t = triangulate_members(m);
    if (!t) {
      say("light " + std::to_string(j) + ": its rays are nearly parallel: depth undetermined");
      for (int b : m)
        rep.dropped.push_back(blobs[b]);
      continue;
    }
    FittedLight f;
    f.ray_rms = t->rms;
    f.observations = static_cast<int>(m.size());
    for (int b : m) {
      f.probes.push_back(blobs[b].probe);
      f.blobs.push_back(blobs[b]);
      f.probe_positions.push_back(origin(b));
    }
    Light& L = f.model;
    L.position = t->point;
    const std::vector<Obs> obs = observations(f);

    // Triangulation put the point in front of every probe, so each distance is > 0.
    std::vector<float> dist;
    Vec3 axis(0.0f);  // light → probes, weighted by the intensity each probe saw
    int resolved = 0;
    for (const Obs& ob : obs) {
      const Vec3 v = ob.probe - L.position;
      const float d = glm::length(v);
      dist.push_back(d);
      axis += (v / d) * (luminance(ob.blob->flux) * d * d);
      resolved += ob.blob->resolved;
    }
    axis = glm::length(axis) > 0.0f ? glm::normalize(axis) : Vec3(0.0f, -1.0f, 0.0f);
    const bool shape_seen = resolved >= std::max<int>(2, (f.observations + 1) / 2);

    // Sphere-equivalent radius per probe: Ω_eff · d² = π r² (an upper bound when unresolved:
    // a sub-pixel emitter's peak pixel is only partly covered).
    std::vector<float> radius;
    for (std::size_t i = 0; i < obs.size(); ++i)
      radius.push_back(std::sqrt(obs[i].blob->effective_solid_angle / kPi) * dist[i]);
    const float r_est = std::max(median(radius), 1e-4f);

    // Rectangle: resolved and elongated on its own plane.
    bool is_rect = false;
    if (shape_seen) {
      NormalSearch ns = search_normal(obs, L.position);
      for (int round = 0; round < 2 && ns.ok; ++round) {
        const Vec3 x = planar_centre(obs, L.position, ns.normal, min_angle);
        const NormalSearch next = search_normal(obs, x);
        if (!next.ok) break;
        L.position = x;
        ns = next;
      }
      if (ns.ok) {
        const PlaneFit& pf = ns.fit;
        const Eigen2 e = eigen2(pf.cov);
        const float aspect =
            e.minor > 0.0 ? static_cast<float>(std::sqrt(e.major / e.minor)) : 1.0f;
        f.notes.push_back("plane fit: normal uncertainty " + num(glm::degrees(ns.uncertainty)) +
                          " deg, in-plane aspect " + num(aspect));
        if (aspect >= o.rect_min_aspect) {
          is_rect = true;
          L.type = LightType::Rect;
          L.direction = ns.normal;
          // The plane moments' centroid is the emitter's centre; the radiance-weighted ray
          // centroid leans towards each probe's nearer (larger-looking) part.
          L.position +=
              static_cast<float>(pf.mean.x) * pf.e1 + static_cast<float>(pf.mean.y) * pf.e2;
          rect_size_from(plane_fit(obs, L.position, L.direction), L, nullptr);
          f.type_observed = true;
          f.size_observed = true;
          f.orientation_observed = ns.uncertainty <= o.rect_normal_tolerance;
        }
      }
    }
    if (!is_rect) {
      // Probes that look straight at the fitted point and see nothing there: the light is
      // directional (a spot) or occluded. Occlusion cannot be told from the probes alone, so a
      // spot is declared only when one cone around the axis separates the seeing from the dark.
      std::vector<Vec3> seen_dirs, dark_dirs;
      for (const Obs& ob : obs)
        seen_dirs.push_back(glm::normalize(ob.probe - L.position));
      int mixed = 0;
      for (std::size_t k = 0; k < probes.size(); ++k) {
        if (std::find(f.probes.begin(), f.probes.end(), static_cast<int>(k)) != f.probes.end()) {
          continue;
        }
        const Vec3 v = L.position - probes[k].position;
        const float d = glm::length(v);
        if (!(d > 0.0f)) continue;
        const float px = kPi / probes[k].image.height;
        const float bright =
            max_luminance_near(probes[k], v / d, std::max(1.5f * px, 1.2f * r_est / d));
        if (bright > stats[k].threshold) {
          ++mixed;  // bright there but not associated (merged with another blob, partly hidden)
          continue;
        }
        dark_dirs.push_back(-v / d);
      }
      const int dark = static_cast<int>(dark_dirs.size());
      // Axis candidates: the intensity-weighted mean direction and the centre of the smallest
      // cone holding every seeing probe; keep the one that best separates seeing from dark.
      float seen_max = 0.0f, dark_min = kPi;
      const auto margin_of = [&](const Vec3& a, float& smax, float& dmin) {
        smax = 0.0f;
        dmin = kPi;
        for (const Vec3& u : seen_dirs)
          smax = std::max(smax, angle_between(u, a));
        for (const Vec3& u : dark_dirs)
          dmin = std::min(dmin, angle_between(u, a));
        return dmin - smax;
      };
      float best_margin = margin_of(axis, seen_max, dark_min);
      {
        const Vec3 cap = enclosing_cap_centre(seen_dirs, axis);
        float smax = 0.0f, dmin = kPi;
        if (margin_of(cap, smax, dmin) > best_margin) {
          best_margin = dmin - smax;
          axis = cap;
          seen_max = smax;
          dark_min = dmin;
        }
      }
      if (dark > 0 && dark_min > seen_max) {
        L.type = LightType::Spot;
        L.direction = axis;
        f.type_observed = true;
        f.orientation_observed = true;
        f.cone_half_angle_min = seen_max;
        f.cone_half_angle_max = dark_min;
        // Where in [seen, dark] the edge lies and how it fades is not observed.
        L.cone_angle = seen_max + dark_min;
        L.falloff = 0.0f;
        f.notes.push_back("spot: seen by " + std::to_string(f.observations) + " probes within " +
                          num(glm::degrees(seen_max)) + " deg of the axis, dark for " +
                          std::to_string(dark) + " from " + num(glm::degrees(dark_min)) + " deg");
      } else {
        // Seen alike from every probe: a sphere, a disk whose cone holds all probes or a
        // square panel would look the same, so the type is assumed, not observed.
        L.type = LightType::Point;
        L.direction = axis;
        f.notes.push_back(dark > 0 ? "point: " + std::to_string(dark) +
                                         " probes dark in its direction, not separable by a "
                                         "cone (occluded?): type not observed"
                                   : "point: seen by every probe that looks its way: type "
                                     "not observed");
      }
      if (mixed > 0) {
        f.notes.push_back(std::to_string(mixed) +
                          " probes bright in its direction without an associated blob");
      }
      // Disk radius from the projected area Ω·d² = π r² cos α; sphere radius from Ω·d² = π r².
      std::vector<float> rr;
      for (std::size_t i = 0; i < obs.size(); ++i) {
        const float c =
            L.type == LightType::Spot
                ? std::max(0.2f, glm::dot(glm::normalize(obs[i].probe - L.position), L.direction))
                : 1.0f;
        rr.push_back(radius[i] / std::sqrt(c));
      }
      L.radius = std::max(median(rr), 1e-4f);
      f.size_observed = shape_seen;
    }
    if (const auto e = fit_emission(L, obs)) L.emission = *e;
    f.notes.push_back(std::string("size ") +
                      (f.size_observed ? "measured" : "an upper bound (unresolved)"));
    fits.push_back(std::move(f));
  }

  // 4. Lit surfaces are not lights. A resolved candidate facing a brighter light and no
  // brighter than that light could make a white diffuse surface there (L ≤ E/π, E = I cos/D²)
  // is a pool of its light: e.g. the floor under a spot, the only bright thing in probes
  // outside the cone. A spot's on-axis intensity is not observed (only its value towards the
  // probes), so inside a spot's possible cone a candidate 100 × dimmer than the spot counts.
  const auto radiance_of = [](const FittedLight& f) {
    float best = 0.0f;
    for (const LightBlob& b : f.blobs)
      best = std::max(best, luminance(b.resolved ? b.core_radiance : b.peak));
    return best;
  };
  std::vector<char> secondary(fits.size(), 0);
  std::vector<float> radiances;
  for (const FittedLight& f : fits)
    radiances.push_back(radiance_of(f));
  // Brightest first, so that whether a brighter light is itself a lit surface is settled.
  std::vector<std::size_t> order(fits.size());
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return radiances[a] > radiances[b]; });
  for (const std::size_t c : order) {
    const FittedLight& fc = fits[c];
    const bool resolved = std::any_of(fc.blobs.begin(), fc.blobs.end(),
                                      [](const LightBlob& b) { return b.resolved; });
    if (!resolved) continue;  // its radiance is only bounded below: it may be far brighter
    const float lc = radiances[c];
    const Vec3 nc = fc.model.direction;  // rect normal, or the mean direction towards its probes
    for (std::size_t j = 0; j < fits.size() && !secondary[c]; ++j) {
      if (j == c || secondary[j]) continue;
      const Light& lj = fits[j].model;
      const float lj_rad = radiances[j];
      if (!(lj_rad > lc)) continue;
      const Vec3 v = lj.position - fc.model.position;
      const float dd = glm::length(v);
      if (!(dd > 0.0f)) continue;
      const Vec3 w = v / dd;
      const float facing = glm::dot(nc, w);
      if (facing <= 0.05f) continue;
      float bound = 0.0f;
      const float jl = luminance(lj.emission);
      if (lj.type == LightType::Point) bound = 2.0f * jl * facing / (kPi * dd * dd);
      if (lj.type == LightType::Rect) {
        const float cj = glm::dot(lj.direction, -w);
        if (cj > 0.0f) bound = 2.0f * jl * lj.width * lj.height * cj * facing / (kPi * dd * dd);
      }
      if (lj.type == LightType::Spot &&
          angle_between(lj.direction, -w) <= fits[j].cone_half_angle_max) {
        bound = std::max(1e-2f * lj_rad, 2.0f * jl * facing / (kPi * dd * dd));
      }
      if (lc <= bound) {
        secondary[c] = 1;
        rep.messages.push_back("candidate at (" + num(fc.model.position.x) + ", " +
                               num(fc.model.position.y) + ", " + num(fc.model.position.z) +
                               "), radiance " + num(lc) + ", is explained as a surface lit by " +
                               "the light at (" + num(lj.position.x) + ", " + num(lj.position.y) +
                               ", " + num(lj.position.z) + "): dropped");
        for (const LightBlob& b : fc.blobs)
          rep.dropped.push_back(b);
      }
    }
  }
  std::vector<FittedLight> out;
  for (std::size_t c = 0; c < fits.size(); ++c) {
    if (secondary[c]) continue;
    fits[c].model.id = "slf-" + std::to_string(out.size());
    out.push_back(std::move(fits[c]));
  }
  return out;
}

void match_lights(std::vector<FittedLight>& fits, std::span<const Light> scene_lights,
                  float max_distance) {
  struct Pair {
    float d;
    std::size_t f, s;
  };
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < fits.size(); ++i) {
    for (std::size_t j = 0; j < scene_lights.size(); ++j) {
      const float d = glm::length(fits[i].model.position - scene_lights[j].position);
      if (std::isfinite(d) && d <= max_distance) pairs.push_back({d, i, j});
    }
  }
  std::stable_sort(pairs.begin(), pairs.end(),
                   [](const Pair& a, const Pair& b) { return a.d < b.d; });
  std::vector<char> fit_used(fits.size(), 0), scene_used(scene_lights.size(), 0);
  for (const Pair& p : pairs) {
    if (fit_used[p.f] || scene_used[p.s]) continue;
    fit_used[p.f] = scene_used[p.s] = 1;
    FittedLight& f = fits[p.f];
    const Light& s = scene_lights[p.s];
    Light m = f.model;
    const LightType fitted = m.type;
    m.id = s.id;
    if (!f.type_observed) m.type = s.type;
    const bool same_type = m.type == fitted;
    const bool orientation_known = same_type && f.orientation_observed;
    if (!orientation_known && s.type != LightType::Point) {
      m.direction = s.direction;
      m.tangent = s.tangent;
    }
    const std::vector<Obs> obs = observations(f);
    switch (m.type) {
      case LightType::Point:
      case LightType::Spot:
        if (!(same_type && f.size_observed) && s.type != LightType::Rect) m.radius = s.radius;
        if (m.type == LightType::Spot && s.type == LightType::Spot) {
          // The cone's exact edge and fade are not observable (only bracketed by the probes).
          m.cone_angle = s.cone_angle;
          m.falloff = s.falloff;
        }
        break;
      case LightType::Rect: {
        m.two_sided = s.type == LightType::Rect ? s.two_sided : m.two_sided;
        if (!(same_type && f.orientation_observed && f.size_observed)) {
          // Re-measure the size on the declared plane when the blobs show the shape.
          const PlaneFit pf = plane_fit(obs, m.position, m.direction);
          const bool resolved = std::all_of(f.blobs.begin(), f.blobs.end(),
                                            [](const LightBlob& b) { return b.resolved; });
          if (pf.ok && resolved) {
            m.position +=
                static_cast<float>(pf.mean.x) * pf.e1 + static_cast<float>(pf.mean.y) * pf.e2;
            rect_size_from(plane_fit(obs, m.position, m.direction), m,
                           s.type == LightType::Rect ? &s.tangent : nullptr);
          } else if (s.type == LightType::Rect) {
            m.width = s.width;
            m.height = s.height;
          }
        }
        break;
      }
    }
    m.direction = glm::normalize(m.direction);
    if (const auto e = fit_emission(m, obs)) m.emission = *e;
    f.model = m;
    f.matched_id = s.id;
    f.match_distance = p.d;
  }
}

std::size_t drop_reflections(std::vector<FittedLight>& fits, const Scene& room, SlfReport* report) {
  const auto glossy = [&](int surface) {
    const int m = room.surfaces[static_cast<std::size_t>(surface)].material;
    return m >= 0 && m < static_cast<int>(room.materials.size()) && room.materials[m] &&
           room.materials[m]->glossy_lobe().has_value();
  };
  bool any = false;
  for (int s = 0; s < static_cast<int>(room.surfaces.size()); ++s)
    any = any || glossy(s);
  if (!any) return 0;
  Scene geometry = room;
  geometry.lights.clear();
  const EmbreeDevice device;
  const RenderScene scene(device, std::move(geometry));
  std::size_t dropped = 0;
  std::vector<FittedLight> kept;
  for (FittedLight& f : fits) {
    std::size_t through = 0;
    std::string surface;
    for (const Vec3& p : f.probe_positions) {
      const Vec3 d = f.model.position - p;
      const float len = glm::length(d);
      if (!(len > 0.0f) || !is_finite(d)) continue;
      const auto hit = scene.intersect(Ray{p, d / len, 0.0f, len});
      if (hit && hit->surface >= 0 && glossy(hit->surface))
        ++through, surface = room.surfaces[static_cast<std::size_t>(hit->surface)].name;
    }
    if (!f.matched_id.empty() || 2 * through <= f.probe_positions.size()) {
      kept.push_back(std::move(f));
      continue;
    }
    if (report != nullptr) {
      report->messages.push_back("light " + f.model.id + ": seen by " + std::to_string(through) +
                                 " of its " + std::to_string(f.probe_positions.size()) +
                                 " probes through glossy surface '" + surface +
                                 "': a reflection, not a light: dropped");
    }
    ++dropped;
  }
  fits = std::move(kept);
  return dropped;
}

std::size_t confine_lights(std::vector<FittedLight>& fits, const Bounds3& room, SlfReport* report,
                           float drop_distance) {
  if (room.empty()) return 0;
  const auto point = [](const Vec3& p) {
    return "(" + num(p.x) + ", " + num(p.y) + ", " + num(p.z) + ")";
  };
  const std::string box = point(room.lo) + " - " + point(room.hi);
  std::size_t moved = 0;
  std::vector<FittedLight> kept;
  for (FittedLight& f : fits) {
    Light& m = f.model;
    if (!is_finite(m.position) || room.contains(m.position)) {
      kept.push_back(std::move(f));
      continue;
    }
    const Vec3 was = m.position;
    const float outside = glm::length(was - glm::clamp(was, room.lo, room.hi));
    if (f.matched_id.empty() && outside > drop_distance) {
      if (report != nullptr) {
        report->messages.push_back("light " + m.id + ": fitted at " + point(was) + ", " +
                                   num(outside) + " m outside the room " + box +
                                   " and matching no light of the scene: dropped");
      }
      continue;
    }
    const Vec3 extent = room.extent();
    const float size = m.type == LightType::Rect ? 0.0f : std::max(m.radius, 0.0f);
    const float margin = std::min(0.01f + size, 0.25f * std::min({extent.x, extent.y, extent.z}));
    m.position = glm::clamp(was, room.lo + Vec3(margin), room.hi - Vec3(margin));
    if (const auto e = fit_emission(m, observations(f))) m.emission = *e;
    f.moved_into_room = glm::length(m.position - was);
    const std::string message = "light " + m.id + ": fitted at " + point(was) +
                                ", outside the room " + box + "; moved " + num(f.moved_into_room) +
                                " m into it, to " + point(m.position) +
                                ": a denser capture would place it better";
    f.notes.push_back(message);
    if (report != nullptr) report->messages.push_back(message);
    ++moved;
    kept.push_back(std::move(f));
  }
  fits = std::move(kept);
  return moved;
}

}  // namespace tilf::ilf
