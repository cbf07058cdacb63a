#pragma once
// Angles between directions, for test tolerances.
#include <tilf/render/math.hpp>

#include <algorithm>
#include <cmath>

namespace tilf::test {

inline float angle_deg(const Vec3& a, const Vec3& b) {
  return glm::degrees(
      std::acos(std::clamp(glm::dot(glm::normalize(a), glm::normalize(b)), -1.0f, 1.0f)));
}

}  // namespace tilf::test
