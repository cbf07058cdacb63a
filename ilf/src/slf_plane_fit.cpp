#include "slf_plane_fit.hpp"

#include <tilf/render/onb.hpp>

#include <algorithm>
#include <cmath>

#include "slf_triangulation.hpp"

namespace tilf::ilf::slf {
namespace {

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

}  // namespace

std::vector<Obs> observations(const FittedLight& f) {
  std::vector<Obs> obs;
  for (std::size_t i = 0; i < f.blobs.size() && i < f.probe_positions.size(); ++i)
    obs.push_back({&f.blobs[i], f.probe_positions[i]});
  return obs;
}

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

}  // namespace tilf::ilf::slf
