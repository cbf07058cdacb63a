#include <tilf/capture/libcamera_exposure.hpp>

#include <libcamera/control_ids.h>

#include <cmath>
#include <stdexcept>

namespace tilf::capture {
namespace {

const libcamera::ControlInfo& require_control(const libcamera::ControlInfoMap& info,
                                              const libcamera::ControlId& id,
                                              const std::string& camera) {
  const auto it = info.find(&id);
  if (it == info.end())
    throw std::runtime_error("camera '" + camera + "' has no '" + id.name() +
                             "' control: it cannot take a bracket at fixed exposure");
  return it->second;
}

template <typename T>
void check_range(const libcamera::ControlInfo& range, T value, const std::string& camera,
                 const std::string& control, const std::string& what) {
  const T lo = range.min().get<T>(), hi = range.max().get<T>();
  if (value < lo || value > hi)
    throw std::runtime_error("camera '" + camera + "': " + what + " is outside its '" + control +
                             "' range [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

}  // namespace

libcamera::ControlList libcamera_exposure_controls(const libcamera::ControlInfoMap& info,
                                                   const LibcameraExposure& s,
                                                   const std::string& camera) {
  namespace lc = libcamera;
  if (!(s.exposure_time > 0.0) || !std::isfinite(s.exposure_time) || s.exposure_time > 2000.0)
    throw std::invalid_argument("camera '" + camera + "': exposure time must be in (0, 2000] s");
  if (s.analogue_gain && !(*s.analogue_gain > 0.0f))
    throw std::invalid_argument("camera '" + camera + "': analogue gain must be > 0");
  // Every control is checked before any is set: a refused bracket changes nothing.
  require_control(info, lc::controls::AeEnable, camera);
  const lc::ControlInfo& exposure = require_control(info, lc::controls::ExposureTime, camera);
  const auto micros = static_cast<std::int32_t>(std::lround(s.exposure_time * 1e6));
  check_range(exposure, micros, camera, "ExposureTime",
              "exposure " + std::to_string(s.exposure_time) + " s");
  if (s.analogue_gain) {
    const lc::ControlInfo& gain = require_control(info, lc::controls::AnalogueGain, camera);
    check_range(gain, *s.analogue_gain, camera, "AnalogueGain",
                "analogue gain " + std::to_string(*s.analogue_gain));
  }
  lc::ControlList list(info);
  list.set(lc::controls::AeEnable, false);
  list.set(lc::controls::ExposureTime, micros);
  if (s.analogue_gain) list.set(lc::controls::AnalogueGain, *s.analogue_gain);
  return list;
}

LibcameraBracketExposure::LibcameraBracketExposure(
    const libcamera::ControlInfoMap& info, std::string camera,
    std::optional<libcamera::ControlList> started_with)
    : info_(info),
      camera_(std::move(camera)),
      started_with_(std::move(started_with)),
      controls_(info) {}

double LibcameraBracketExposure::lock(const ExposureSetting& s) {
  LibcameraExposure e{s.exposure_time, std::nullopt};
  if (s.gain) e.analogue_gain = static_cast<float>(*s.gain);
  controls_ = libcamera_exposure_controls(info_, e, camera_);
  return static_cast<double>(controls_.get(libcamera::controls::ExposureTime).value_or(0)) * 1e-6;
}

std::string LibcameraBracketExposure::restore() {
  if (started_with_) {
    controls_ = *started_with_;
    return "";
  }
  libcamera::ControlList automatic(info_);
  if (info_.find(&libcamera::controls::AeEnable) != info_.end())
    automatic.set(libcamera::controls::AeEnable, true);
  controls_ = std::move(automatic);
  return "";
}

}  // namespace tilf::capture
