#include <tilf/capture/exposure_lock.hpp>

#include <libv4l2.h>
#include <linux/videodev2.h>

#include <cerrno>
#include <cmath>
#include <stdexcept>

#include "errno_text.hpp"

namespace tilf::capture {
namespace {

std::string control_name(std::uint32_t id) {
  switch (id) {
    case V4L2_CID_EXPOSURE_AUTO:
      return "exposure, auto";
    case V4L2_CID_EXPOSURE_ABSOLUTE:
      return "exposure, absolute";
    case V4L2_CID_GAIN:
      return "gain";
    default:
      return "control " + std::to_string(id);
  }
}

class V4l2Controls final : public CameraControls {
 public:
  explicit V4l2Controls(const V4l2Device& device) : device_(device) {}

  std::optional<ControlRange> query(std::uint32_t id) override {
    v4l2_queryctrl q{};
    q.id = id;
    if (v4l2_ioctl(device_.fd(), VIDIOC_QUERYCTRL, &q) < 0) return std::nullopt;
    if ((q.flags & V4L2_CTRL_FLAG_DISABLED) != 0) return std::nullopt;
    return ControlRange{q.minimum, q.maximum, q.step > 0 ? q.step : 1};
  }

  std::optional<std::int64_t> get(std::uint32_t id) override {
    v4l2_control c{};
    c.id = id;
    if (v4l2_ioctl(device_.fd(), VIDIOC_G_CTRL, &c) < 0) return std::nullopt;
    return c.value;
  }

  void set(std::uint32_t id, std::int64_t value) override {
    v4l2_control c{};
    c.id = id;
    c.value = static_cast<std::int32_t>(value);
    if (v4l2_ioctl(device_.fd(), VIDIOC_S_CTRL, &c) < 0)
      throw std::runtime_error("V4L2 device " + device_.path() + ": setting '" + control_name(id) +
                               "' to " + std::to_string(value) +
                               " failed: " + detail::errno_text(errno));
  }

  std::string device() const override { return "V4L2 device " + device_.path(); }

 private:
  const V4l2Device& device_;
};

ControlRange require(CameraControls& c, std::uint32_t id) {
  const std::optional<ControlRange> r = c.query(id);
  if (!r)
    throw std::runtime_error(c.device() + " has no '" + control_name(id) +
                             "' control: it cannot take a bracket at fixed exposure");
  return *r;
}

std::int64_t control_value(CameraControls& c, std::uint32_t id, const ControlRange& r, double value,
                           const std::string& what) {
  const auto steps =
      std::llround((value - static_cast<double>(r.min)) / static_cast<double>(r.step));
  const std::int64_t v = r.min + steps * r.step;
  if (v < r.min || v > r.max)
    throw std::runtime_error(c.device() + ": " + what + " is outside its '" + control_name(id) +
                             "' range [" + std::to_string(r.min) + ", " + std::to_string(r.max) +
                             "]");
  return v;
}

std::string format_gain(double g) {
  return g == std::round(g) ? std::to_string(std::llround(g)) : std::to_string(g);
}

class ControlsExposure final : public ExposureControl {
 public:
  explicit ControlsExposure(CameraControls& controls) : controls_(controls) {}
  std::string device() const override { return controls_.device(); }
  double lock(const ExposureSetting& setting) override {
    if (!saved_) saved_.emplace(controls_);
    return lock_exposure(controls_, setting);
  }
  std::string restore() override {
    if (!saved_) return "";
    std::string failed = saved_->restore();
    saved_.reset();
    return failed;
  }

 private:
  CameraControls& controls_;
  std::optional<SavedExposure> saved_;
};

}  // namespace

std::unique_ptr<ExposureControl> exposure_through(CameraControls& controls) {
  return std::make_unique<ControlsExposure>(controls);
}

std::unique_ptr<CameraControls> v4l2_controls(const V4l2Device& device) {
  return std::make_unique<V4l2Controls>(device);
}

double lock_exposure(CameraControls& c, const ExposureSetting& s) {
  if (!(s.exposure_time > 0.0) || !std::isfinite(s.exposure_time))
    throw std::invalid_argument(c.device() + ": exposure time must be > 0 s");
  // Every control is checked before any is changed: a camera that cannot take the whole
  // setting is left as it was.
  const ControlRange mode = require(c, V4L2_CID_EXPOSURE_AUTO);
  const ControlRange exposure = require(c, V4L2_CID_EXPOSURE_ABSOLUTE);
  std::optional<ControlRange> gain;
  if (s.gain) gain = require(c, V4L2_CID_GAIN);
  if (V4L2_EXPOSURE_MANUAL < mode.min || V4L2_EXPOSURE_MANUAL > mode.max)
    throw std::runtime_error(c.device() + ": its 'exposure, auto' control has no manual mode");
  const std::int64_t units =
      control_value(c, V4L2_CID_EXPOSURE_ABSOLUTE, exposure, s.exposure_time / 100e-6,
                    "exposure " + std::to_string(s.exposure_time) + " s");
  std::int64_t gain_value = 0;
  if (gain)
    gain_value = control_value(c, V4L2_CID_GAIN, *gain, *s.gain, "gain " + format_gain(*s.gain));
  c.set(V4L2_CID_EXPOSURE_AUTO, V4L2_EXPOSURE_MANUAL);
  c.set(V4L2_CID_EXPOSURE_ABSOLUTE, units);
  if (gain) c.set(V4L2_CID_GAIN, gain_value);
  return static_cast<double>(units) * 100e-6;
}

SavedExposure::SavedExposure(CameraControls& controls) : controls_(controls) {
  for (const std::uint32_t id : {V4L2_CID_GAIN, V4L2_CID_EXPOSURE_ABSOLUTE, V4L2_CID_EXPOSURE_AUTO})
    if (controls.query(id))
      if (const std::optional<std::int64_t> v = controls.get(id)) saved_.emplace_back(id, *v);
}

SavedExposure::~SavedExposure() {
  if (!restored_) restore();  // its failures have no one to tell, and must not throw
}

std::string SavedExposure::restore() {
  restored_ = true;
  std::string failures;
  for (const auto& [id, value] : saved_) {
    try {
      if (controls_.get(id) != value) controls_.set(id, value);
    } catch (const std::exception& e) {
      failures += (failures.empty() ? "" : "; ") + std::string(e.what());
    }
  }
  return failures;
}

}  // namespace tilf::capture
