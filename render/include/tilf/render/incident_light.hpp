#pragma once
// Radiance arriving along a ray that leaves the local scene (nothing was hit). The reference
// path tracer uses black; the ILF implements it to light synthetic objects with captured light.
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>

namespace tilf {

class IncidentLight {
 public:
  virtual ~IncidentLight() = default;
  // Radiance arriving at ray.origin from direction ray.dir (unit).
  virtual Rgb radiance(const Ray& ray) const = 0;
  // True when the light is stored where it leaves the room's surfaces, so a ray from anywhere
  // in the room reads what it meets; false when only rays through the capture region do.
  virtual bool answers_anywhere() const { return false; }
};

class BlackIncidentLight final : public IncidentLight {
 public:
  Rgb radiance(const Ray&) const override { return Rgb(0.0f); }
};

}  // namespace tilf
