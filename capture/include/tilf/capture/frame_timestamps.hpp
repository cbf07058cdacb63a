#pragma once
// The per-frame timestamp sidecar of a replay clip (docs/frame-sources.md):
//   {"format": "tilf-frame-timestamps", "version": 1, "t_ns": [0, 33333333, ...]}
// One entry per video frame in decode order, nanoseconds on any fixed clock (typically
// CLOCK_MONOTONIC of the recording host), strictly increasing. Written by the footage
// generator and by recorders, read by replay:// sources.
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace tilf::capture {

struct FrameTimestamps {
  std::vector<std::int64_t> t_ns;
  // Optional "exposure_s": each frame's exposure time in seconds (a recorded bracket); empty,
  // or one positive time per frame.
  std::vector<double> exposure_s;
};

// Throws std::runtime_error naming the path and the field ("t_ns[4]: not after t_ns[3]") when
// the file is missing, not JSON, has the wrong format/version, is empty or not strictly
// increasing.
FrameTimestamps read_frame_timestamps(const std::filesystem::path& path);

// Validates as the reader does (so nothing unreadable is ever written), then writes the file.
void write_frame_timestamps(const std::filesystem::path& path, const FrameTimestamps& ts);

// Empty when valid, otherwise the reason ("t_ns[4]: 100 is not after t_ns[3] = 100").
std::string validate_frame_timestamps(const FrameTimestamps& ts);

}  // namespace tilf::capture
