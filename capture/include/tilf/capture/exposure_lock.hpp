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
  // Throws std::runtime_error naming the device and control when the camera refuses the value.
  virtual void set(std::uint32_t id, std::int64_t value) = 0;
  virtual std::string device() const = 0;
};

// The controls of an open V4L2 device (VIDIOC_QUERYCTRL, VIDIOC_S_CTRL through libv4l2).
std::unique_ptr<CameraControls> v4l2_controls(const V4l2Device& device);

struct ExposureSetting {
  double exposure_time = 0.0;        // seconds, > 0
  std::optional<std::int64_t> gain;  // the camera's gain units; nullopt: left as it is
};

// Switches auto exposure off and sets the exposure (and gain); returns the exposure time set,
// rounded to the control's units and step. Throws std::runtime_error naming the device and
// the control: missing ("has no 'exposure, absolute' control"), or the value out of its range.
double lock_exposure(CameraControls& controls, const ExposureSetting& setting);

}  // namespace tilf::capture
