#include "libcamera_manager.hpp"

#include <cstring>
#include <mutex>
#include <stdexcept>
#include <string>

namespace tilf::capture {
namespace {

// Guards creation and destruction together, so a new manager is never built while the old
// one is still being torn down. Process-wide by necessity (see the header).
std::mutex& manager_mutex() {
  static std::mutex m;
  return m;
}

struct StartedManager {
  std::unique_ptr<libcamera::CameraManager> manager = std::make_unique<libcamera::CameraManager>();

  ~StartedManager() {
    const std::lock_guard lock(manager_mutex());
    if (!manager) return;
    manager->stop();
    manager.reset();
  }
};

}  // namespace

std::shared_ptr<libcamera::CameraManager> shared_camera_manager() {
  static std::weak_ptr<StartedManager> current;  // guarded by manager_mutex()
  std::unique_lock lock(manager_mutex());
  if (auto held = current.lock()) return {held, held->manager.get()};
  auto holder = std::make_shared<StartedManager>();
  if (const int rc = holder->manager->start(); rc != 0) {
    holder->manager.reset();  // never started: nothing to stop
    lock.unlock();            // ~StartedManager takes the lock
    throw std::runtime_error("libcamera: CameraManager::start failed: " +
                             std::string(std::strerror(-rc)));
  }
  current = holder;
  return {holder, holder->manager.get()};
}

}  // namespace tilf::capture
