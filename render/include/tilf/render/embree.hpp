#pragma once
// RAII over one Embree 3 device and one static triangle scene: closest hit and occlusion for
// single rays and for batches (rtcIntersect1M / rtcOccluded1M streams). Thread-safe for
// queries once committed.
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>

#include <embree3/rtcore.h>

#include <atomic>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>

namespace tilf {

class EmbreeDevice {
 public:
  // config is Embree's device string, e.g. "threads=2" or "isa=avx2"; errors throw.
  explicit EmbreeDevice(const std::string& config = "");
  RTCDevice get() const { return device_.get(); }
  // What the device's scenes hold now (Embree's memory monitor): their BVHs and buffers.
  std::int64_t memory_bytes() const { return bytes_->load(std::memory_order_relaxed); }

 private:
  // Before device_: released after it, as the monitor may report the device's last frees.
  std::unique_ptr<std::atomic<std::int64_t>> bytes_;
  struct Release {
    void operator()(RTCDevice d) const { rtcReleaseDevice(d); }
  };
  std::unique_ptr<RTCDeviceTy, Release> device_;
};

class RayScene {
 public:
  explicit RayScene(const EmbreeDevice& device);

  // Adds a triangle mesh; returns its geometry id (0, 1, 2, ... in order of addition).
  // Degenerate triangles are kept in the index space and never hit.
  std::uint32_t add_triangles(std::span<const Vec3> vertices, std::span<const glm::uvec3> indices);
  // Analytic spheres (Embree's sphere points), one geometry; prim_id is the index in the span.
  // Rays starting inside a sphere hit its far side.
  std::uint32_t add_spheres(std::span<const Vec3> centers, std::span<const float> radii);
  // Analytic discs facing normals (hit from both sides), one geometry.
  std::uint32_t add_discs(std::span<const Vec3> centers, std::span<const float> radii,
                          std::span<const Vec3> normals);
  void commit();

  std::optional<Hit> intersect(const Ray& ray) const;
  bool occluded(const Ray& ray) const;

  // Batch forms: out[i] / blocked[i] for rays[i], through rtcIntersect1M / rtcOccluded1M.
  // Coherent: rays that start close together in similar directions (a tile's camera rays),
  // which Embree traces as packets; otherwise incoherent, no ordering assumed.
  enum class Coherence { Incoherent, Coherent };
  void intersect(std::span<const Ray> rays, std::span<Hit> out,
                 Coherence coherence = Coherence::Incoherent) const;
  void occluded(std::span<const Ray> rays, std::span<std::uint8_t> blocked,
                Coherence coherence = Coherence::Incoherent) const;

  Bounds3 bounds() const;

 private:
  struct Release {
    void operator()(RTCScene s) const { rtcReleaseScene(s); }
  };
  // Commits geom, attaches it and drops our reference; returns its geometry id.
  std::uint32_t attach(RTCGeometry geom);

  RTCDevice device_;
  std::unique_ptr<RTCSceneTy, Release> scene_;
  bool committed_ = false;
};

std::string embree_version();

}  // namespace tilf
