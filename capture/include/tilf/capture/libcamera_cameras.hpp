#pragma once
// Cameras that libcamera (0.0.3 API) can see on this host.
#include <string>
#include <vector>

namespace tilf::capture {

// Starts a camera manager, lists camera ids, stops it. Throws if the manager cannot start.
std::vector<std::string> list_libcamera_cameras();

std::string libcamera_version();

}  // namespace tilf::capture
