#pragma once
// Linear HDR images from files: OpenEXR (.exr, through render's reader) and Radiance RGBE
// (.hdr, .pic, through OpenCV), the two formats published light probes come in.
#include <tilf/render/image.hpp>

#include <filesystem>

namespace tilf::capture {

// Throws std::runtime_error naming the file when it cannot be read or has another extension.
// Pixels are as stored (callers check finiteness: load_probe_set names the pixel).
Image read_hdr_file(const std::filesystem::path& path);

}  // namespace tilf::capture
