#pragma once
// The character-device major number Linux gives every V4L2 device node (video, vbi, radio,
// metadata: Documentation/admin-guide/devices.txt), checked before a device is opened.
namespace tilf::capture::detail {

inline constexpr unsigned kV4l2Major = 81;

}  // namespace tilf::capture::detail
