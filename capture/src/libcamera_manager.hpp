#pragma once
// The process's libcamera CameraManager. libcamera 0.0.3 aborts (LOG Fatal) when a second
// CameraManager is constructed while one exists, so every user in tilf (camera listing, each
// libcamera:// source) shares one started manager; it is stopped when the last user lets go.
#include <libcamera/camera_manager.h>

#include <memory>

namespace tilf::capture {

// A started manager; throws std::runtime_error when it cannot start.
std::shared_ptr<libcamera::CameraManager> shared_camera_manager();

}  // namespace tilf::capture
