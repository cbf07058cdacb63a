#pragma once
// A capture session: for each probe position in turn, the next bracket of frames from a frame
// source is merged (hdr_merge), unwrapped (probe_unwrap) and written as probe_NNNN.exr with its
// mask, and probes.json is rewritten with every probe so far, so a session interrupted at probe
// 30 leaves probes 1-29 valid. Each frame must carry its exposure time (Frame::exposure_time:
// replay:// reads it from its sidecar's exposure_s).
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_manifest.hpp>
#include <tilf/capture/probe_unwrap.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace tilf::capture {

struct ProbeSessionSpec {
  std::vector<Vec3> positions;  // the probes' positions (the ball's centre), in capture order
  int bracket_size = 5;         // frames per probe
  std::optional<CameraResponse> response;
  MergeOptions merge;
  UnwrapSpec unwrap;
  ProbeManifest manifest;  // scene, hash, capture region, light state; its probes are replaced
};

// Runs the session into out_dir; progress receives one line per probe. Throws
// std::runtime_error naming the probe and the frame on any failure (the source ended inside a
// bracket, a frame without exposure time, a bracket that does not merge or unwrap); the
// probes finished before stay in out_dir/probes.json.
ProbeManifest run_probe_session(FrameSource& source, const ProbeSessionSpec& spec,
                                const std::filesystem::path& out_dir,
                                const std::function<void(const std::string&)>& progress);

}  // namespace tilf::capture
