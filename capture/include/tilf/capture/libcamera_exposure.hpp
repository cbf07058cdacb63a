#pragma once
// Manual exposure for a bracket through libcamera 0.0.3's controls: AeEnable off, ExposureTime
// (microseconds, int32) and AnalogueGain (float), each checked against the camera's
// ControlInfoMap before a request carries them, so that a camera without one fails with its
// name. Includes libcamera's headers: link PkgConfig::LIBCAMERA.
#include <tilf/capture/exposure_lock.hpp>

#include <libcamera/controls.h>

#include <string>

namespace tilf::capture {

struct LibcameraExposure {
  double exposure_time = 0.0;          // seconds, > 0
  std::optional<float> analogue_gain;  // nullopt: left to the camera
};

// The controls to pass to Camera::start() (or a request) for `setting` on a camera whose
// controls are `info`; throws std::runtime_error naming the camera and the control when it is
// missing ("camera 'x' has no 'ExposureTime' control: it cannot take a bracket at fixed
// exposure") or the value lies outside its range, std::invalid_argument for a bad setting.
libcamera::ControlList libcamera_exposure_controls(const libcamera::ControlInfoMap& info,
                                                   const LibcameraExposure& setting,
                                                   const std::string& camera);

}  // namespace tilf::capture
