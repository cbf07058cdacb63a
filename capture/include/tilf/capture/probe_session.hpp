#pragma once
// A capture session: for each probe position in turn, the next bracket of frames from a frame
// source is merged (hdr_merge), unwrapped (probe_unwrap) and written as probe_NNNN.exr with its
// mask, and probes.json is rewritten with every probe so far, so a session interrupted at probe
// 30 leaves probes 1-29 valid. With exposure_0ev set, the source's camera must take a set
// exposure (FrameSource::exposure_control(): v4l2://, libcamera://), and each frame of a
// bracket is taken after the camera's exposure (and gain) is locked to it, and the camera is
// set back as it was when the session ends, finished or not (ExposureControl::restore());
// otherwise each frame must carry its exposure time
// (Frame::exposure_time: replay:// reads it from its sidecar's exposure_s).
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_lock.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_manifest.hpp>
#include <tilf/capture/probe_unwrap.hpp>

#include <filesystem>
#include <functional>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace tilf::capture {

struct ProbeSessionSpec {
  std::vector<Vec3> positions;  // the probes' positions (the ball's centre), in capture order
  // Instead of positions: probe_count probes, each's position asked for before its bracket
  // (--pose tag:ID: the stand's tag seen by the tracker camera); throws to stop the session.
  std::function<Vec3(std::size_t probe)> position_of;
  std::size_t probe_count = 0;
  int bracket_size = 5;  // frames per probe
  // > 0: the 0 EV exposure time (s), each frame's set through the source's controls to
  // exposure_0ev · 2^bracket_ev[i] (bracket_ev holds bracket_size stops); gain with it.
  double exposure_0ev = 0.0;
  std::vector<double> bracket_ev;
  std::optional<double> gain;
  std::optional<CameraResponse> response;
  MergeOptions merge;
  UnwrapSpec unwrap;
  ProbeManifest manifest;  // scene, hash, capture region, light state; its probes are replaced
};

// Runs the session into out_dir; progress receives one line per probe. Throws
// std::runtime_error naming the probe and the frame on any failure (the source ended inside a
// bracket, a frame without exposure time, a bracket that does not merge or unwrap); the
// probes finished before stay in out_dir/probes.json.
// One bracket through a camera's exposure control: for each exposure time in turn the exposure
// (and gain) locked, the source's frames_in_flight() frames dropped, as they were exposed
// before the change, and the next frame kept with the exposure time the camera was set to
// (rounded to its units). A camera that reports each frame's exposure (libcamera's metadata)
// has frames dropped until one reports the time set, up to kMaxLateFrames more. Throws
// std::runtime_error naming the device and the control the camera lacks or refuses, the
// camera when no frame reports the exposure set, or the source when it ends.
inline constexpr int kMaxLateFrames = 8;
std::vector<Frame> take_controlled_bracket(FrameSource& source, ExposureControl& exposure,
                                           std::span<const double> times,
                                           std::optional<double> gain);

ProbeManifest run_probe_session(FrameSource& source, const ProbeSessionSpec& spec,
                                const std::filesystem::path& out_dir,
                                const std::function<void(const std::string&)>& progress);

}  // namespace tilf::capture
