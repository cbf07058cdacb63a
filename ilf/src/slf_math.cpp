#include "slf_math.hpp"

#include <algorithm>
#include <cstdio>
#include <numbers>

namespace tilf::ilf::slf {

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

float median(std::vector<float> v) {
  if (v.empty()) return 0.0f;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

float angle_between(const Vec3& a, const Vec3& b) {
  return std::acos(std::clamp(glm::dot(a, b), -1.0f, 1.0f));
}

}  // namespace tilf::ilf::slf
