#include <tilf/capture/libcamera_cameras.hpp>

#include <libcamera/libcamera.h>

#include "libcamera_manager.hpp"

namespace tilf::capture {

std::vector<std::string> list_libcamera_cameras() {
  // The shared manager: a second one would abort the process while a source is open.
  const std::shared_ptr<libcamera::CameraManager> manager = shared_camera_manager();
  std::vector<std::string> ids;
  for (const auto& camera : manager->cameras())
    ids.push_back(camera->id());
  return ids;
}

std::string libcamera_version() {
  return libcamera::CameraManager::version();
}

}  // namespace tilf::capture
