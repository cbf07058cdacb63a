#pragma once
// RAII over one Embree 3 device and one static triangle scene: closest hit and occlusion for
// single rays and for batches (rtcIntersect1M / rtcOccluded1M streams). Thread-safe for
// queries once committed.
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>

#include <embree3/rtcore.h>
#include <emmintrin.h>

#include <atomic>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <span>
#include <string>
#include <vector>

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
  // An exact disc facing normal, hit from both sides: the two triangles of the square around
  // it, whose hits outside the radius an Embree filter drops. It shares the triangles' BVH;
  // Embree's own disc points have a BVH of their own, which cost every ray in the scene about
  // as much as all of a room's triangles. The hit's ng is along normal; prim_id is 0 or 1.
  std::uint32_t add_disc(const Vec3& center, float radius, const Vec3& normal);
  void commit();

  // Single rays, inline below: a path tracer's every bounce goes through them.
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
  // A triangle geometry holding the mesh, not yet attached (the caller owns the reference).
  RTCGeometry new_triangles(std::span<const Vec3> vertices, std::span<const glm::uvec3> indices);
  // Commits geom, attaches it and drops our reference; returns its geometry id.
  std::uint32_t attach(RTCGeometry geom);

  // What a disc's filter reads, at an address that stays put while the scene exists.
  struct DiscData {
    Vec3 center;
    float radius2;
  };
  // Embree's filter of a disc's square, for intersection and occlusion alike.
  static void keep_hits_on_the_disc(const RTCFilterFunctionNArguments* args);

  std::vector<std::unique_ptr<DiscData>> discs_;
  RTCDevice device_;
  std::unique_ptr<RTCSceneTy, Release> scene_;
  bool committed_ = false;
};

std::string embree_version();

namespace embree_detail {

// Debian's Embree is built with assertions: a NaN/Inf ray aborts the process. Such rays are
// answered as misses before they reach Embree.
// The origin's bound also fails NaN and Inf, and tnear >= 0 fails NaN.
inline bool valid(const Ray& r) {
  constexpr float kLarge = 1e18f;  // below Embree's FLT_LARGE bound on origins
  return glm::all(glm::lessThan(glm::abs(r.origin), Vec3(kLarge))) && is_finite(r.dir) &&
         r.tnear >= 0.0f && !std::isnan(r.tfar);
}

// Embree reads a ray with 16-byte loads; a ray written just before as separate floats would
// stall each of them (a store cannot forward to a wider load), so whole 16-byte rows are
// stored: org + tnear, dir + time, tfar + mask + id + flags.
static_assert(offsetof(RTCRay, tnear) == 12 && offsetof(RTCRay, time) == 28 &&
              offsetof(RTCRay, flags) == 44 && sizeof(RTCRay) == 48);
static_assert(offsetof(RTCRayHit, hit) == 48 && offsetof(RTCHit, v) == 16 &&
              offsetof(RTCHit, instID) == 28 && sizeof(RTCRayHit) == 80);
inline void write_rtc(const Ray& r, RTCRay& out) {
  _mm_store_ps(&out.org_x, _mm_setr_ps(r.origin.x, r.origin.y, r.origin.z, r.tnear));
  _mm_store_ps(&out.dir_x, _mm_setr_ps(r.dir.x, r.dir.y, r.dir.z, 0.0f));
  _mm_store_si128(reinterpret_cast<__m128i*>(&out.tfar),
                  _mm_setr_epi32(std::bit_cast<int>(r.tfar), -1, 0, 0));  // mask: all
}

// The ray, and a hit that says "none" (geomID, primID and instID invalid).
inline void write_rtc(const Ray& r, RTCRayHit& out) {
  write_rtc(r, out.ray);
  _mm_store_ps(&out.hit.Ng_x, _mm_setzero_ps());
  _mm_store_si128(reinterpret_cast<__m128i*>(&out.hit.v), _mm_setr_epi32(0, -1, -1, -1));
}

inline Hit from_rtc(const RTCRayHit& rh) {
  Hit h;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
  h.t = rh.ray.tfar;
  h.geom_id = rh.hit.geomID;
  h.prim_id = rh.hit.primID;
  h.uv = Vec2(rh.hit.u, rh.hit.v);
  h.ng = Vec3(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  return h;
}

}  // namespace embree_detail

inline std::optional<Hit> RayScene::intersect(const Ray& ray) const {
  if (!embree_detail::valid(ray)) return std::nullopt;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(16) RTCRayHit rh;
  embree_detail::write_rtc(ray, rh);
  rtcIntersect1(scene_.get(), &ctx, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return std::nullopt;
  return embree_detail::from_rtc(rh);
}

inline bool RayScene::occluded(const Ray& ray) const {
  if (!embree_detail::valid(ray)) return false;
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  alignas(16) RTCRay r;
  embree_detail::write_rtc(ray, r);
  rtcOccluded1(scene_.get(), &ctx, &r);
  return r.tfar == -INFINITY;  // Embree marks an occluded ray by setting tfar to -inf
}

}  // namespace tilf
