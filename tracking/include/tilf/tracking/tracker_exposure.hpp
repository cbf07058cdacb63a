#pragma once
// The tracker camera's exposure, settled before tracking: brightness is only a measure of the
// lamps when the camera's exposure stays put. A camera whose exposure can be set (v4l2://,
// libcamera://) is locked as the config's camera.lock asks (auto exposure off, exposure time
// and gain; the time the camera actually took is reported back and scales the exposure
// model); without camera.lock such a camera is refused, or with allow_auto tracked with a loud
// warning that brightness is an estimate. A recorded clip keeps the exposure it was recorded
// with (each frame's exposure_s when its sidecar has them, else the config's).
#include <tilf/capture/frame_source.hpp>
#include <tilf/tracking/tracking_config.hpp>

#include <optional>
#include <string>

namespace tilf::tracking {

struct TrackerExposure {
  bool locked = false;             // this call locked the camera (restore it afterwards)
  std::optional<double> exposure;  // the exposure model's exposure to track with; unset: config's
  std::string message;             // what was done, for the log
  bool estimating = false;         // brightness is an estimate (an unlocked live camera)
};

// Throws std::runtime_error naming the device and what is missing: a live camera and no
// camera.lock (unless allow_auto), or a camera without the control the lock needs
// (ExposureControl::lock's error).
TrackerExposure settle_exposure(capture::FrameSource& source, const TrackerCamera& camera,
                                bool allow_auto);

}  // namespace tilf::tracking
