#pragma once
// Which frame sources a URI that came from the network may open (docs/frame-sources.md,
// "Sources from the network"). The CLI's operator opens any local file with
// open_frame_source(uri); the service's sessions go through a SourcePolicy:
//   replay://  only regular files under the media root (relative paths resolve against it,
//              symlinks are resolved before the check); no media root: replay is refused;
//   v4l2://    only V4L2 character devices (major 81), checked before the device is opened;
//   libcamera:// only by camera id (matched against libcamera's list, never opened as a file);
//   no NUL or control characters anywhere in the path or the parameters.
// A refusal is a FrameSourceError naming the rule ("replay path is outside the media root"),
// never what a file outside the root holds or whether it exists.
#include <tilf/capture/frame_source.hpp>

#include <filesystem>
#include <memory>
#include <optional>
#include <string>

namespace tilf::capture {

class SourcePolicy {
 public:
  // Throws std::invalid_argument when media_root is not an existing directory.
  explicit SourcePolicy(const std::optional<std::filesystem::path>& media_root = std::nullopt);

  // The media root, canonical (symlinks resolved); nullopt: replay:// is refused.
  const std::optional<std::filesystem::path>& media_root() const { return media_root_; }

  // The canonical path of a replay file (clip or sidecar, `what` names which in messages) if it
  // is a regular file under the media root; throws FrameSourceError "<uri>: <rule>" otherwise.
  std::filesystem::path confine(const std::string& uri, const std::string& path,
                                const std::string& what) const;

 private:
  std::optional<std::filesystem::path> media_root_;
};

// Parses the URI, applies the policy, then opens the source (see open_frame_source).
std::unique_ptr<FrameSource> open_frame_source(const std::string& uri, const SourcePolicy& policy);

}  // namespace tilf::capture
