#pragma once
// Manual exposure for a bracket through libcamera 0.0.3's controls: AeEnable off, ExposureTime
// (microseconds, int32) and AnalogueGain (float), each checked against the camera's
// ControlInfoMap before a request carries them, so that a camera without one fails with its
// name. Includes libcamera's headers: link PkgConfig::LIBCAMERA.
#include <tilf/capture/exposure_lock.hpp>

#include <libcamera/controls.h>

#include <optional>
#include <string>
#include <utility>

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

// A libcamera camera's exposure set frame by frame: lock() checks the setting against the
// camera's controls (libcamera_exposure_controls) and holds it for every request queued from
// then on; restore() holds the controls the stream started with instead (the URI's locked
// exposure, else auto exposure: AeEnable on). The frame source applies
// controls() to each request it queues; the frames' metadata then reports the exposure used.
class LibcameraBracketExposure final : public ExposureControl {
 public:
  // info: the camera's controls, outliving this object; started_with: what Camera::start() was
  // given (nullopt: nothing, so auto exposure).
  LibcameraBracketExposure(const libcamera::ControlInfoMap& info, std::string camera,
                           std::optional<libcamera::ControlList> started_with);
  std::string device() const override { return "camera '" + camera_ + "'"; }
  double lock(const ExposureSetting& setting) override;
  std::string restore() override;
  // What each request queued now carries (empty before the first lock()).
  const libcamera::ControlList& controls() const { return controls_; }

 private:
  const libcamera::ControlInfoMap& info_;
  std::string camera_;
  std::optional<libcamera::ControlList> started_with_;
  libcamera::ControlList controls_;
};

}  // namespace tilf::capture
