#pragma once
// Manual exposure for a bracket: a camera's auto exposure switched off and its exposure time
// and gain fixed, through its controls. V4L2: V4L2_CID_EXPOSURE_AUTO = V4L2_EXPOSURE_MANUAL,
// V4L2_CID_EXPOSURE_ABSOLUTE (units of 100 µs), V4L2_CID_GAIN. Each control is queried before
// it is set, so a camera without one fails with its name, never with a bare ioctl error.
#include <tilf/capture/v4l2_device.hpp>

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace tilf::capture {

struct ControlRange {
  std::int64_t min = 0, max = 0, step = 1;
};

// A camera's controls by V4L2 control id (an interface, so that the logic is tested without a
// device).
class CameraControls {
 public:
  virtual ~CameraControls() = default;
  // The control's range, or nullopt when the camera has no such control (or it is disabled).
  virtual std::optional<ControlRange> query(std::uint32_t id) = 0;
  // The control's current value, or nullopt when the camera has no such control or cannot
  // read it.
  virtual std::optional<std::int64_t> get(std::uint32_t id) = 0;
  // Throws std::runtime_error naming the device and control when the camera refuses the value.
  virtual void set(std::uint32_t id, std::int64_t value) = 0;
  virtual std::string device() const = 0;
};

// The controls of an open V4L2 device (VIDIOC_QUERYCTRL, VIDIOC_S_CTRL through libv4l2).
std::unique_ptr<CameraControls> v4l2_controls(const V4l2Device& device);

struct ExposureSetting {
  double exposure_time = 0.0;  // seconds, > 0
  std::optional<double> gain;  // the camera's gain units; nullopt: left as it is
};

// A camera whose exposure a bracket sets frame by frame, whatever its API (v4l2://:
// exposure_through below; libcamera://: LibcameraBracketExposure).
class ExposureControl {
 public:
  virtual ~ExposureControl() = default;
  virtual std::string device() const = 0;
  // Auto exposure off, the exposure (and gain) set for the frames that follow; returns the
  // exposure time set, rounded as the camera rounds it. Throws std::runtime_error naming the
  // device and the control it lacks or refuses, having changed nothing.
  virtual double lock(const ExposureSetting& setting) = 0;
  // The camera as it was before the first lock(); returns "" or the failures, each naming its
  // control.
  virtual std::string restore() = 0;
};

// Switches auto exposure off and sets the exposure (and gain); returns the exposure time set,
// rounded to the control's units and step. Throws std::runtime_error naming the device and
// the control: missing ("has no 'exposure, absolute' control"), or the value out of its range.
double lock_exposure(CameraControls& controls, const ExposureSetting& setting);

// The exposure controls as a camera had them before a bracket (its mode, exposure and gain,
// those it has), set back by restore() or else on destruction: a webcam left in manual
// exposure shows every later scene at the bracket's last stop.
class SavedExposure {
 public:
  explicit SavedExposure(CameraControls& controls);
  SavedExposure(const SavedExposure&) = delete;
  SavedExposure& operator=(const SavedExposure&) = delete;
  ~SavedExposure();
  // The gain and exposure first, then the mode (a camera may refuse an exposure while in auto
  // mode), each only if it changed; every control is tried. Returns "" or the failures, each
  // naming its control.
  std::string restore();

 private:
  CameraControls& controls_;
  std::vector<std::pair<std::uint32_t, std::int64_t>> saved_;  // in the order to set back
  bool restored_ = false;
};

// Exposure through a camera's V4L2 controls: lock() is lock_exposure, and the controls are
// saved (SavedExposure) at the first lock() for restore().
std::unique_ptr<ExposureControl> exposure_through(CameraControls& controls);

}  // namespace tilf::capture
