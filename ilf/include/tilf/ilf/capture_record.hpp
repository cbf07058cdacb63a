#pragma once
// What a capture recorded that DCP replays (capture_views.hpp): each probe's pose, lat-long size
// and mask, the options ilf::build chose its views with, and the light state the probes were
// taken under. Plain data: build_ilf fills it, the .tilf stores it in binary sections
// (ilf_file.hpp, docs/ilf-format.md), and check_capture_record() is what every reader relies
// on, so that nothing downstream re-checks a field or guesses a default.
#include <tilf/render/light_state.hpp>
#include <tilf/render/math.hpp>

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace tilf::ilf {

inline constexpr int kMaxCaptureViews = 8;               // views blended per entry or texel
inline constexpr std::size_t kMaxCaptureProbes = 65535;  // CaptureViews packs probe indices
inline constexpr int kMaxProbeHeight = 32767;            // so that width = 2 · height fits 16 bits
inline constexpr float kMaxLightMarginPixels = 1024.0f;
inline constexpr float kMaxFootprintExponent = 64.0f;

// Row-major pixel indices [first, first + count) of a probe's lat-long image.
struct PixelRun {
  std::uint32_t first = 0, count = 0;
  std::uint64_t end() const { return std::uint64_t{first} + count; }
  bool operator==(const PixelRun&) const = default;
};

struct CapturedProbe {
  Vec3 position{0.0f};        // scene frame, m
  Mat3 orientation{1.0f};     // probe frame → scene frame, a rotation (LightProbe::orientation)
  int width = 0, height = 0;  // lat-long pixels, width = 2 · height
  // The pixels its mask marks unmeasured: runs sorted, disjoint, inside the image, none
  // empty (a mirror ball's mask is a few runs per row, where a bitmap would not be).
  std::vector<PixelRun> masked;

  std::size_t pixel_count() const { return static_cast<std::size_t>(width) * height; }
  bool operator==(const CapturedProbe&) const = default;
};

struct CaptureRecord {
  std::vector<CapturedProbe> probes;
  // Probe views ilf::build blended per table entry (probes_per_entry) or per atlas texel
  // (views_per_texel), in [1, kMaxCaptureViews].
  int views_per_entry = 4;
  // Atlas: a view's weight falls off as (best footprint / its footprint)^this.
  float footprint_exponent = 8.0f;
  // Lamps' footprints in the probes, widened by this many pixels, were filled in.
  float light_margin_pixels = 0.25f;
  // The light state the probes were taken under, as the probe manifest gives it (ids and
  // bounds checked; validate_light_state against the room before use). Absent: the capture
  // did not say, and the room's declared state holds.
  std::optional<LightState> light_state;
};

// Throws std::invalid_argument naming the field (e.g. "capture probes[2].masked[5]: ...") if
// the record breaks one of the bounds above, or a position or orientation is not finite, or
// an orientation is not a rotation (columns unit and orthogonal within 1e-3, determinant +1).
void check_capture_record(const CaptureRecord& record);

// A probe's pixels with valid == 0 as runs; none if valid is empty (no mask).
std::vector<PixelRun> masked_runs(std::span<const std::uint8_t> valid);
// The runs as a per-pixel map (1: masked) of pixels pixels; empty if there are no runs. The runs
// must have passed check_capture_record.
std::vector<std::uint8_t> masked_pixels(std::span<const PixelRun> runs, std::size_t pixels);

}  // namespace tilf::ilf
