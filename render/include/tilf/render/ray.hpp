#pragma once
// A ray and what it hit: plain data every module passes around, apart from Embree's header
// (embree.hpp, which traces them).
#include <tilf/render/math.hpp>

#include <cstdint>

namespace tilf {

struct Ray {
  Vec3 origin{0.0f};
  Vec3 dir{0.0f, 0.0f, 1.0f};
  float tnear = 0.0f;
  float tfar = INFINITY;
};

// Embree's RTC_INVALID_GEOMETRY_ID (checked in embree.cpp).
inline constexpr std::uint32_t kNoGeometry = 0xFFFFFFFFu;

struct Hit {
  float t = INFINITY;
  std::uint32_t geom_id = kNoGeometry;
  std::uint32_t prim_id = kNoGeometry;
  Vec2 uv{0.0f};  // barycentrics of vertices 1 and 2
  Vec3 ng{0.0f};  // geometric normal, unnormalised, as Embree returns it (v0v1 x v0v2 order)

  bool valid() const { return geom_id != kNoGeometry; }
};

}  // namespace tilf
