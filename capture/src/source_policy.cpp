#include <tilf/capture/frame_source_uri.hpp>
#include <tilf/capture/source_policy.hpp>

#include <sys/stat.h>
#include <sys/sysmacros.h>

#include <algorithm>
#include <stdexcept>
#include <system_error>

#include "frame_source_openers.hpp"
#include "uri_text.hpp"
#include "v4l2_major.hpp"

namespace tilf::capture {
namespace {

namespace fs = std::filesystem;

using detail::is_control_char;
using detail::printable;

[[noreturn]] void refuse(const std::string& uri, const std::string& rule) {
  throw FrameSourceError(printable(uri + ": " + rule));
}

void refuse_control_characters(const FrameSourceUri& uri) {
  const auto bad = [](const std::string& s) {
    return std::any_of(s.begin(), s.end(), is_control_char);
  };
  if (bad(uri.path)) refuse(uri.text, "control characters are not allowed in the path");
  for (const auto& [key, value] : uri.params) {
    if (bad(key) || bad(value))
      refuse(uri.text, "control characters are not allowed in parameter '" + printable(key) + "'");
  }
}

// Component by component, so that /media/clips2 is not taken for a file under /media/clips.
bool is_under(const fs::path& path, const fs::path& root) {
  const auto [r, p] = std::mismatch(root.begin(), root.end(), path.begin(), path.end());
  return r == root.end();
}

}  // namespace

SourcePolicy::SourcePolicy(const std::optional<fs::path>& media_root) {
  if (!media_root) return;
  std::error_code ec;
  fs::path root = fs::canonical(*media_root, ec);
  if (ec || !fs::is_directory(root, ec))
    throw std::invalid_argument("media root '" + media_root->string() + "' is not a directory");
  media_root_ = std::move(root);
}

fs::path SourcePolicy::confine(const std::string& uri, const std::string& path,
                               const std::string& what) const {
  if (!media_root_) {
    refuse(uri,
           "replay:// is refused: the service has no media root (start it with --media-root DIR "
           "to replay files under DIR)");
  }
  // Relative paths are taken against the root (an absolute one replaces it). weakly_canonical
  // resolves every symlink and '..' of the part that exists, so the check below sees the file
  // that opening would reach. One message for every way out, so a refusal says nothing about
  // what lies outside the root.
  std::error_code ec;
  const fs::path resolved = fs::weakly_canonical(*media_root_ / fs::path(path), ec);
  if (ec || !is_under(resolved, *media_root_)) refuse(uri, what + " is outside the media root");
  const fs::file_status status = fs::status(resolved, ec);
  if (!fs::exists(status)) refuse(uri, what + ": no such file in the media root");
  if (!fs::is_regular_file(status)) {
    refuse(uri, what + " is not a regular file (directories, FIFOs and devices are refused)");
  }
  return resolved;
}

std::unique_ptr<FrameSource> open_frame_source(const std::string& uri, const SourcePolicy& policy) {
  FrameSourceUri parsed = parse_frame_source_uri(uri);
  refuse_control_characters(parsed);
  if (parsed.scheme == "v4l2") {
    const V4l2SourceOptions options = v4l2_options(parsed);
    // Before anything is opened (opening a device file can act: a watchdog arms, a tape
    // rewinds), and with one answer for a missing file and a wrong one.
    struct stat st {};
    if (::stat(options.device.c_str(), &st) != 0 || !S_ISCHR(st.st_mode) ||
        ::major(st.st_rdev) != detail::kV4l2Major) {
      refuse(uri, "v4l2 device must be a V4L2 character device (e.g. /dev/video0)");
    }
    return open_v4l2_source(options);
  }
  if (parsed.scheme == "libcamera") {
    // The id is only looked up in libcamera's list of cameras, never opened as a path.
    return open_libcamera_source(libcamera_options(parsed));
  }
  // replay: the clip first, since the default sidecar is looked for next to the resolved clip.
  if (!parsed.path.empty()) parsed.path = policy.confine(uri, parsed.path, "replay path").string();
  for (auto& [key, value] : parsed.params) {
    if (key == "timestamps" && !value.empty())
      value = policy.confine(uri, value, "timestamps path").string();
  }
  ReplaySourceOptions options = replay_options(parsed);
  options.uri = printable(uri);
  options.timestamps = policy.confine(uri, options.timestamps.string(), "timestamps path");
  return open_replay_source(options);
}

}  // namespace tilf::capture
