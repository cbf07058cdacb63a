#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/probe_session.hpp>
#include <tilf/render/image_io.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace tilf::capture {
namespace {

std::string probe_name(std::size_t index, const char* suffix) {
  char name[40];
  std::snprintf(name, sizeof name, "probe_%04zu%s", index, suffix);
  return name;
}

// The next bracket from the source, each frame with its exposure time.
std::vector<Frame> take_bracket(FrameSource& source, int size, std::size_t probe,
                                std::vector<double>& times) {
  std::vector<Frame> frames;
  times.clear();
  while (static_cast<int>(frames.size()) < size) {
    std::optional<Frame> f = source.next();
    if (!f)
      throw std::runtime_error(source.info().uri + ": the source ended after " +
                               std::to_string(frames.size()) + " of probe " +
                               std::to_string(probe) + "'s " + std::to_string(size) + " frames");
    if (!(f->exposure_time > 0.0))
      throw std::runtime_error(
          source.info().uri + ": frame " + std::to_string(f->sequence) + " (probe " +
          std::to_string(probe) +
          ") has no exposure time: a session needs a source that reports it (replay:// with "
          "exposure_s in its timestamp sidecar), or --exposure to set it through the camera's "
          "controls (v4l2://)");
    times.push_back(f->exposure_time);
    frames.push_back(std::move(*f));
  }
  return frames;
}

// The next frame, or an error naming the source when it ended.
Frame next_frame(FrameSource& source, std::size_t taken, std::size_t size) {
  std::optional<Frame> f = source.next();
  if (!f)
    throw std::runtime_error(source.info().uri + ": the source ended after " +
                             std::to_string(taken) + " of a bracket's " + std::to_string(size) +
                             " frames");
  return std::move(*f);
}

// Sets the camera back when a session ends on an error (restore() after a restore() changes
// nothing: the session's own call reports its failures).
struct ExposureRestore {
  ExposureControl* exposure;
  ~ExposureRestore() {
    try {
      if (exposure != nullptr) exposure->restore();
    } catch (...) {  // a destructor must not throw; the session's error is the one to report
    }
  }
};

void write_manifest(const std::filesystem::path& path, const ProbeManifest& m) {
  write_atomically(path, [&](const std::filesystem::path& tmp) { write_probe_manifest(tmp, m); });
}

}  // namespace

std::vector<Frame> take_controlled_bracket(FrameSource& source, ExposureControl& exposure,
                                           std::span<const double> times,
                                           std::optional<double> gain) {
  const int in_flight = std::max(source.frames_in_flight(), 0);
  std::vector<Frame> frames;
  for (const double t : times) {
    const double set = exposure.lock({t, gain});
    for (int k = 0; k < in_flight; ++k)
      next_frame(source, frames.size(), times.size());
    Frame f = next_frame(source, frames.size(), times.size());
    // 0.5 %: a sensor rounds to its line time.
    const auto reports_other = [&](const Frame& g) {
      return g.exposure_time > 0.0 && std::abs(g.exposure_time - set) > 0.005 * set;
    };
    for (int late = 0; reports_other(f); ++late) {
      if (late == kMaxLateFrames)
        throw std::runtime_error(exposure.device() + ": " + std::to_string(in_flight + late + 1) +
                                 " frames after setting the exposure to " + std::to_string(set) +
                                 " s, the camera still reports " + std::to_string(f.exposure_time) +
                                 " s");
      f = next_frame(source, frames.size(), times.size());
    }
    f.exposure_time = set;
    frames.push_back(std::move(f));
  }
  return frames;
}

ProbeManifest run_probe_session(FrameSource& source, const ProbeSessionSpec& spec,
                                const std::filesystem::path& out_dir,
                                const std::function<void(const std::string&)>& progress) {
  const std::size_t count = spec.position_of ? spec.probe_count : spec.positions.size();
  if (count == 0) throw std::invalid_argument("capture probes: no probe positions");
  if (spec.bracket_size < 2)
    throw std::invalid_argument("capture probes: a bracket needs at least two exposures");
  ExposureControl* const exposure = spec.exposure_0ev > 0.0 ? source.exposure_control() : nullptr;
  std::vector<double> set_times;  // the bracket's exposure times, when the session sets them
  if (spec.exposure_0ev > 0.0) {
    if (!std::isfinite(spec.exposure_0ev))
      throw std::invalid_argument("capture probes: the 0 EV exposure time must be finite");
    if (exposure == nullptr)
      throw std::runtime_error(source.info().uri +
                               ": --exposure needs a source whose camera's exposure can be set "
                               "(v4l2://, libcamera://); this one reports each frame's (replay:// "
                               "sidecar)");
    if (static_cast<int>(spec.bracket_ev.size()) != spec.bracket_size)
      throw std::invalid_argument("capture probes: the bracket has " +
                                  std::to_string(spec.bracket_ev.size()) + " stops for " +
                                  std::to_string(spec.bracket_size) + " frames");
    for (const double ev : spec.bracket_ev)
      set_times.push_back(spec.exposure_0ev * std::exp2(ev));
  }
  // The camera set back when the session ends, however it ends.
  const ExposureRestore restore_at_exit{exposure};
  std::filesystem::create_directories(out_dir);
  ProbeManifest manifest = spec.manifest;
  manifest.probes.clear();
  // Without a scene's, the capture region is the probes' bounds so far.
  const bool grow_region = manifest.capture_region.empty();
  for (std::size_t i = 0; i < count; ++i) {
    const std::string what = "probe " + std::to_string(i);
    Vec3 position;
    try {
      position = spec.position_of ? spec.position_of(i) : spec.positions[i];
    } catch (const std::runtime_error& e) {
      throw std::runtime_error(what + ": its position: " + e.what());
    }
    std::vector<double> times;
    std::vector<Frame> frames;
    if (exposure != nullptr) {
      try {
        frames = take_controlled_bracket(source, *exposure, set_times, spec.gain);
      } catch (const std::runtime_error& e) {
        throw std::runtime_error(what + ": " + e.what());
      }
      for (const Frame& f : frames)
        times.push_back(f.exposure_time);
    } else {
      frames = take_bracket(source, spec.bracket_size, i, times);
    }
    HdrImage hdr;
    UnwrappedProbe probe;
    try {
      hdr = merge_frames(frames, times, spec.response, spec.merge);
      probe = unwrap_probe(hdr.image, spec.unwrap, what);
    } catch (const std::exception& e) {
      throw std::runtime_error(source.info().uri + ": " + what + ": " + e.what());
    }
    ProbeRecord rec;
    rec.id = static_cast<int>(i);
    rec.image = probe_name(i, ".exr");
    rec.mask = probe_name(i, ".mask.png");
    rec.position = position;
    if (grow_region) manifest.capture_region.extend(position);
    rec.width = probe.image.width;
    rec.height = probe.image.height;
    write_probe_mask(out_dir / rec.mask, probe.valid, rec.width, rec.height);
    write_atomically(out_dir / rec.image,
                     [&](const std::filesystem::path& tmp) { write_exr(tmp, probe.image); });
    manifest.probes.push_back(rec);
    write_manifest(out_dir / "probes.json", manifest);
    char line[200];
    std::snprintf(line, sizeof line,
                  "probe %zu/%zu at (%.3f, %.3f, %.3f): %.1f stops, %.1f %% clipped everywhere, "
                  "%.0f %% of the sphere valid -> %s",
                  i + 1, count, rec.position.x, rec.position.y, rec.position.z,
                  hdr.report.dynamic_range_stops, 100.0 * hdr.report.clipped_everywhere,
                  100.0 * probe.valid_fraction, rec.image.c_str());
    progress(line);
    // Once: every probe of a session is photographed alike.
    if (i == 0)
      if (const std::string w = resolution_warning(probe, what); !w.empty()) progress(w);
  }
  if (exposure != nullptr)
    if (const std::string failed = exposure->restore(); !failed.empty())
      progress("the camera's exposure could not all be set back: " + failed);
  return manifest;
}

}  // namespace tilf::capture
