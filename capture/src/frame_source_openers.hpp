#pragma once
// The scheme-specific openers behind open_frame_source (private to the capture library).
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/frame_source_uri.hpp>

#include <memory>

namespace tilf::capture {

std::unique_ptr<FrameSource> open_v4l2_source(const V4l2SourceOptions& options);
std::unique_ptr<FrameSource> open_libcamera_source(const LibcameraSourceOptions& options);
std::unique_ptr<FrameSource> open_replay_source(const ReplaySourceOptions& options);

}  // namespace tilf::capture
