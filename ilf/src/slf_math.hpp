#pragma once
// Small numeric helpers shared by the SLF stages (slf.cpp): glm has no symmetric eigensolver.
#include <tilf/render/math.hpp>

#include <glm/mat2x2.hpp>
#include <glm/mat3x3.hpp>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace tilf::ilf::slf {

using glm::dmat2;
using glm::dmat3;
using glm::dvec2;
using glm::dvec3;

inline constexpr float kInf = INFINITY;

// Smallest eigenvalue of a symmetric 3x3 matrix (closed form, Smith 1961).
double smallest_eigenvalue(const dmat3& a);

// Eigenvalues and the major eigenvector of a symmetric 2x2 matrix.
struct Eigen2 {
  double major = 0.0, minor = 0.0;
  dvec2 major_axis{1.0, 0.0};
};
Eigen2 eigen2(const dmat2& c);

float median(std::vector<float> v);
float angle_between(const Vec3& a, const Vec3& b);
// A number for a report message (%g, `prec` significant digits). Inline: messages concatenate
// it, and GCC 12 warns falsely (-Wstringop-overflow) where it cannot see the string's size.
inline std::string num(float v, int prec = 3) {
  char b[32];
  std::snprintf(b, sizeof b, "%.*g", prec, static_cast<double>(v));
  return b;
}

}  // namespace tilf::ilf::slf
