#include <tilf/render/embree.hpp>
#include <tilf/render/onb.hpp>

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <stdexcept>

static_assert(tilf::kNoGeometry == RTC_INVALID_GEOMETRY_ID);

namespace tilf {
namespace {

using embree_detail::from_rtc;
using embree_detail::valid;
using embree_detail::write_rtc;

void throw_on_error(RTCDevice device, const char* what) {
  const RTCError err = rtcGetDeviceError(device);
  if (err != RTC_ERROR_NONE) {
    throw std::runtime_error(std::string("Embree: ") + what + " failed with error " +
                             std::to_string(static_cast<int>(err)));
  }
}

// Stands in for an invalid ray in a batch: an empty interval that can hit nothing.
constexpr Ray kEmptyRay{Vec3(0.0f), Vec3(0.0f, 0.0f, 1.0f), 0.0f, -1.0f};

}  // namespace

EmbreeDevice::EmbreeDevice(const std::string& config)
    : bytes_(std::make_unique<std::atomic<std::int64_t>>(0)),
      device_(rtcNewDevice(config.empty() ? nullptr : config.c_str())) {
  if (!device_) {
    throw std::runtime_error("Embree: rtcNewDevice(\"" + config + "\") failed with error " +
                             std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))));
  }
  rtcSetDeviceMemoryMonitorFunction(
      device_.get(),
      [](void* counter, ssize_t bytes, bool) {
        static_cast<std::atomic<std::int64_t>*>(counter)->fetch_add(bytes,
                                                                    std::memory_order_relaxed);
        return true;  // never refuse an allocation
      },
      bytes_.get());
}

RayScene::RayScene(const EmbreeDevice& device)
    : device_(device.get()), scene_(rtcNewScene(device.get())) {
  throw_on_error(device_, "rtcNewScene");
  rtcSetSceneBuildQuality(scene_.get(), RTC_BUILD_QUALITY_HIGH);
}

std::uint32_t RayScene::add_triangles(std::span<const Vec3> vertices,
                                      std::span<const glm::uvec3> indices) {
  if (committed_) throw std::logic_error("RayScene: add_triangles after commit");
  return attach(new_triangles(vertices, indices));
}

RTCGeometry RayScene::new_triangles(std::span<const Vec3> vertices,
                                    std::span<const glm::uvec3> indices) {
  for (const auto& tri : indices) {
    if (tri.x >= vertices.size() || tri.y >= vertices.size() || tri.z >= vertices.size()) {
      throw std::invalid_argument("RayScene: triangle index out of range");
    }
  }
  RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_TRIANGLE);
  throw_on_error(device_, "rtcNewGeometry");
  // Embree reads vertex buffers with 16-byte loads, so one float of padding after the last.
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertices.size() + 1));
  auto* ib = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), indices.size()));
  if (vb == nullptr || ib == nullptr) {
    rtcReleaseGeometry(geom);
    throw_on_error(device_, "rtcSetNewGeometryBuffer");
    throw std::runtime_error("Embree: rtcSetNewGeometryBuffer returned null");
  }
  std::memcpy(vb, vertices.data(), vertices.size() * sizeof(Vec3));
  std::memcpy(ib, indices.data(), indices.size() * sizeof(glm::uvec3));
  return geom;
}

namespace {

// Point geometries store (x, y, z, r) per primitive.
void fill_points(RTCGeometry geom, std::span<const Vec3> centers, std::span<const float> radii) {
  auto* vb = static_cast<float*>(rtcSetNewGeometryBuffer(
      geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT4, 4 * sizeof(float), centers.size()));
  if (vb == nullptr) throw std::runtime_error("Embree: rtcSetNewGeometryBuffer returned null");
  for (std::size_t i = 0; i < centers.size(); ++i) {
    vb[4 * i + 0] = centers[i].x;
    vb[4 * i + 1] = centers[i].y;
    vb[4 * i + 2] = centers[i].z;
    vb[4 * i + 3] = radii[i];
  }
}

void check_points(std::span<const Vec3> centers, std::span<const float> radii) {
  if (centers.size() != radii.size())
    throw std::invalid_argument("RayScene: centers and radii differ in size");
  for (std::size_t i = 0; i < centers.size(); ++i) {
    if (!is_finite(centers[i]) || !std::isfinite(radii[i]) || radii[i] <= 0.0f) {
      throw std::invalid_argument("RayScene: point primitive " + std::to_string(i) +
                                  " needs a finite centre and a radius > 0");
    }
  }
}

}  // namespace

std::uint32_t RayScene::add_spheres(std::span<const Vec3> centers, std::span<const float> radii) {
  if (committed_) throw std::logic_error("RayScene: add_spheres after commit");
  check_points(centers, radii);
  RTCGeometry geom = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SPHERE_POINT);
  throw_on_error(device_, "rtcNewGeometry(sphere)");
  try {
    fill_points(geom, centers, radii);
  } catch (...) {
    rtcReleaseGeometry(geom);
    throw;
  }
  return attach(geom);
}

// A candidate hit, at the distance Embree has put in the ray's tfar, counts only within the
// radius.
void RayScene::keep_hits_on_the_disc(const RTCFilterFunctionNArguments* args) {
  const auto& disc = *static_cast<const DiscData*>(args->geometryUserPtr);
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] == 0) continue;
    const float t = RTCRayN_tfar(args->ray, args->N, i);
    const Vec3 origin(RTCRayN_org_x(args->ray, args->N, i), RTCRayN_org_y(args->ray, args->N, i),
                      RTCRayN_org_z(args->ray, args->N, i));
    const Vec3 dir(RTCRayN_dir_x(args->ray, args->N, i), RTCRayN_dir_y(args->ray, args->N, i),
                   RTCRayN_dir_z(args->ray, args->N, i));
    const Vec3 d = origin + t * dir - disc.center;
    if (!(glm::dot(d, d) <= disc.radius2)) args->valid[i] = 0;
  }
}

std::uint32_t RayScene::add_disc(const Vec3& center, float radius, const Vec3& normal) {
  if (committed_) throw std::logic_error("RayScene: add_disc after commit");
  check_points(std::span(&center, 1), std::span(&radius, 1));
  const Vec3 n = glm::normalize(normal);
  if (!is_finite(n)) throw std::invalid_argument("RayScene: disc normal of zero length");
  // The square's half side is the radius and a little: the rim stays inside under rounding.
  const Onb frame = Onb::from_normal(n);
  const Vec3 u = 1.001f * radius * frame.s, v = 1.001f * radius * frame.t;
  const std::array<Vec3, 4> corners{center - u - v, center + u - v, center + u + v, center - u + v};
  const std::array<glm::uvec3, 2> triangles{glm::uvec3(0, 1, 2), glm::uvec3(0, 2, 3)};
  discs_.push_back(std::make_unique<DiscData>(DiscData{center, radius * radius}));
  RTCGeometry geom = new_triangles(corners, triangles);
  rtcSetGeometryUserData(geom, discs_.back().get());
  rtcSetGeometryIntersectFilterFunction(geom, keep_hits_on_the_disc);
  rtcSetGeometryOccludedFilterFunction(geom, keep_hits_on_the_disc);
  return attach(geom);
}

std::uint32_t RayScene::attach(RTCGeometry geom) {
  rtcCommitGeometry(geom);
  const unsigned id = rtcAttachGeometry(scene_.get(), geom);
  rtcReleaseGeometry(geom);  // the scene holds its own reference
  throw_on_error(device_, "rtcAttachGeometry");
  return id;
}

void RayScene::commit() {
  rtcCommitScene(scene_.get());
  throw_on_error(device_, "rtcCommitScene");
  committed_ = true;
}

namespace {

RTCIntersectContext stream_context(RayScene::Coherence coherence) {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  ctx.flags = coherence == RayScene::Coherence::Coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT
                                                         : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  return ctx;
}

// Embree's streams take at most this many rays per call here, staged on the stack.
constexpr std::size_t kChunk = 256;

}  // namespace

void RayScene::intersect(std::span<const Ray> rays, std::span<Hit> out, Coherence coherence) const {
  if (out.size() < rays.size()) throw std::invalid_argument("RayScene::intersect: out too small");
  RTCIntersectContext ctx = stream_context(coherence);
  std::array<RTCRayHit, kChunk> buf;
  for (std::size_t start = 0; start < rays.size(); start += kChunk) {
    const std::size_t n = std::min(kChunk, rays.size() - start);
    for (std::size_t i = 0; i < n; ++i)
      write_rtc(valid(rays[start + i]) ? rays[start + i] : kEmptyRay, buf[i]);
    rtcIntersect1M(scene_.get(), &ctx, buf.data(), static_cast<unsigned>(n), sizeof(RTCRayHit));
    for (std::size_t i = 0; i < n; ++i)
      out[start + i] = from_rtc(buf[i]);
  }
}

void RayScene::occluded(std::span<const Ray> rays, std::span<std::uint8_t> blocked,
                        Coherence coherence) const {
  if (blocked.size() < rays.size())
    throw std::invalid_argument("RayScene::occluded: out too small");
  RTCIntersectContext ctx = stream_context(coherence);
  std::array<RTCRay, kChunk> buf;
  for (std::size_t start = 0; start < rays.size(); start += kChunk) {
    const std::size_t n = std::min(kChunk, rays.size() - start);
    for (std::size_t i = 0; i < n; ++i) {
      write_rtc(valid(rays[start + i]) ? rays[start + i] : kEmptyRay, buf[i]);
    }
    rtcOccluded1M(scene_.get(), &ctx, buf.data(), static_cast<unsigned>(n), sizeof(RTCRay));
    for (std::size_t i = 0; i < n; ++i)
      blocked[start + i] = buf[i].tfar == -INFINITY ? 1 : 0;
  }
}

Bounds3 RayScene::bounds() const {
  RTCBounds b;
  rtcGetSceneBounds(scene_.get(), &b);
  Bounds3 out;
  out.lo = Vec3(b.lower_x, b.lower_y, b.lower_z);
  out.hi = Vec3(b.upper_x, b.upper_y, b.upper_z);
  return out;
}

std::string embree_version() {
  return RTC_VERSION_STRING;
}

}  // namespace tilf
