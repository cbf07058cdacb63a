#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/probe_session.hpp>
#include <tilf/render/image_io.hpp>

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
      throw std::runtime_error(source.info().uri + ": frame " + std::to_string(f->sequence) +
                               " (probe " + std::to_string(probe) +
                               ") has no exposure time: a session needs a source that reports it "
                               "(replay:// with exposure_s in its timestamp sidecar)");
    times.push_back(f->exposure_time);
    frames.push_back(std::move(*f));
  }
  return frames;
}

void write_manifest(const std::filesystem::path& path, const ProbeManifest& m) {
  write_atomically(path, [&](const std::filesystem::path& tmp) { write_probe_manifest(tmp, m); });
}

}  // namespace

ProbeManifest run_probe_session(FrameSource& source, const ProbeSessionSpec& spec,
                                const std::filesystem::path& out_dir,
                                const std::function<void(const std::string&)>& progress) {
  if (spec.positions.empty()) throw std::invalid_argument("capture probes: no probe positions");
  if (spec.bracket_size < 2)
    throw std::invalid_argument("capture probes: a bracket needs at least two exposures");
  std::filesystem::create_directories(out_dir);
  ProbeManifest manifest = spec.manifest;
  manifest.probes.clear();
  for (std::size_t i = 0; i < spec.positions.size(); ++i) {
    std::vector<double> times;
    const std::vector<Frame> frames = take_bracket(source, spec.bracket_size, i, times);
    const std::string what = "probe " + std::to_string(i);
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
    rec.position = spec.positions[i];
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
                  i + 1, spec.positions.size(), rec.position.x, rec.position.y, rec.position.z,
                  hdr.report.dynamic_range_stops, 100.0 * hdr.report.clipped_everywhere,
                  100.0 * probe.valid_fraction, rec.image.c_str());
    progress(line);
  }
  return manifest;
}

}  // namespace tilf::capture
