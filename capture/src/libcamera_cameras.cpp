#include <tilf/capture/libcamera_cameras.hpp>

#include <libcamera/libcamera.h>

#include <cstring>
#include <memory>
#include <stdexcept>

namespace tilf::capture {

std::vector<std::string> list_libcamera_cameras() {
  auto manager = std::make_unique<libcamera::CameraManager>();
  if (const int rc = manager->start(); rc != 0) {
    throw std::runtime_error("libcamera: CameraManager::start failed: " +
                             std::string(std::strerror(-rc)));
  }
  std::vector<std::string> ids;
  for (const auto& camera : manager->cameras())
    ids.push_back(camera->id());
  manager->stop();
  return ids;
}

std::string libcamera_version() {
  return libcamera::CameraManager::version();
}

}  // namespace tilf::capture
