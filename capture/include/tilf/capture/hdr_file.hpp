#pragma once
// Linear HDR images from files: OpenEXR (.exr, through render's reader) and Radiance RGBE
// (.hdr, .pic, through OpenCV), the two formats published light probes come in.
#include <tilf/render/image.hpp>

#include <filesystem>

namespace tilf::capture {

// Throws std::runtime_error naming the file when it cannot be read, has another extension, or
// holds non-finite or negative pixels.
Image read_hdr_file(const std::filesystem::path& path);

}  // namespace tilf::capture
