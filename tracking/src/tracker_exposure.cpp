#include <tilf/capture/exposure_lock.hpp>
#include <tilf/tracking/tracker_exposure.hpp>

#include <sstream>

#include <stdexcept>

namespace tilf::tracking {
namespace {

std::string seconds(double v) {
  std::ostringstream s;
  s.precision(6);
  s << v << " s";
  return s.str();
}

}  // namespace

TrackerExposure settle_exposure(capture::FrameSource& source, const TrackerCamera& camera,
                                bool allow_auto) {
  TrackerExposure out;
  capture::ExposureControl* control = source.exposure_control();
  const std::string uri = source.info().uri;
  if (control == nullptr) {
    out.message = uri + ": recorded exposure" +
                  (camera.lock ? " (camera.lock applies to live cameras only)" : "");
    return out;
  }
  if (!camera.lock) {
    const std::string what = control->device() +
                             ": exposure not locked (the tracking config has no camera.lock), so "
                             "the camera's auto exposure would read as lights dimming";
    if (!allow_auto) throw std::runtime_error(what + "; add camera.lock or allow auto exposure");
    out.estimating = true;
    out.message = what + ": BRIGHTNESS IS AN ESTIMATE";
    return out;
  }
  const ExposureLock& lock = *camera.lock;
  const double set = control->lock(capture::ExposureSetting{lock.exposure_time, lock.gain});
  out.locked = true;
  // The exposure model's units are the config's: scaled by what the camera actually took.
  out.exposure = camera.exposure * set / lock.exposure_time;
  out.message = control->device() + ": exposure locked at " + seconds(set) +
                " as the camera rounds it (asked " + seconds(lock.exposure_time) + ")" +
                (lock.gain ? ", gain " + std::to_string(*lock.gain) : "");
  return out;
}

}  // namespace tilf::tracking
