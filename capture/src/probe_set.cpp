#include <tilf/capture/hdr_file.hpp>
#include <tilf/capture/probe_set.hpp>
#include <tilf/capture/probe_unwrap.hpp>

#include <cmath>
#include <stdexcept>

namespace tilf::capture {
namespace {

std::string fmt(const Vec3& v) {
  return "(" + std::to_string(v.x) + ", " + std::to_string(v.y) + ", " + std::to_string(v.z) + ")";
}

}  // namespace

ProbeSet load_probe_set(const std::filesystem::path& manifest_path) {
  ProbeSet set;
  set.manifest = read_probe_manifest(manifest_path);
  const ProbeManifest& m = set.manifest;
  const std::string file = manifest_path.string();
  const auto fail = [&](const ProbeRecord& p, const std::string& what) {
    return std::runtime_error(file + ": probe " + std::to_string(p.id) + " (" + p.image +
                              "): " + what);
  };
  if (m.probes.empty()) throw std::runtime_error(file + ": no probes");
  if (m.capture_region.empty()) throw std::runtime_error(file + ": capture_region is empty");
  const std::filesystem::path dir = manifest_path.parent_path();
  Bounds3 spread;
  for (const ProbeRecord& rec : m.probes) {
    if (!m.capture_region.contains(rec.position)) {
      throw fail(rec, "position " + fmt(rec.position) + " lies outside the capture region");
    }
    spread.extend(rec.position);
    const std::filesystem::path image_path = dir / rec.image;
    if (!std::filesystem::exists(image_path)) throw fail(rec, "image file is missing");
    LightProbe probe;
    probe.id = rec.id;
    probe.position = rec.position;
    probe.orientation = rec.orientation;
    try {
      probe.image = read_hdr_file(image_path);  // .exr or Radiance .hdr
    } catch (const std::exception& e) {
      throw fail(rec, std::string("unreadable image: ") + e.what());
    }
    const Image& img = probe.image;
    if (img.width != 2 * img.height) {
      throw fail(rec, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                          ", a lat-long probe needs width = 2 x height");
    }
    if ((rec.width != 0 && rec.width != img.width) ||
        (rec.height != 0 && rec.height != img.height)) {
      throw fail(rec, "image is " + std::to_string(img.width) + "x" + std::to_string(img.height) +
                          " but the manifest says " + std::to_string(rec.width) + "x" +
                          std::to_string(rec.height));
    }
    if (!set.probes.empty() && (img.width != set.probes.front().image.width)) {
      throw fail(rec, "image size differs from the first probe's (" +
                          std::to_string(set.probes.front().image.width) + "x" +
                          std::to_string(set.probes.front().image.height) + ")");
    }
    if (!rec.mask.empty()) {
      try {
        probe.valid = read_probe_mask(dir / rec.mask, img.width, img.height);
      } catch (const std::exception& e) {
        throw fail(rec, std::string("mask: ") + e.what());
      }
    }
    for (int y = 0; y < img.height; ++y) {
      for (int x = 0; x < img.width; ++x) {
        const Rgb& c = img.at(x, y);
        if (!is_finite(c) || c.r < 0.0f || c.g < 0.0f || c.b < 0.0f) {
          throw fail(rec, "pixel (" + std::to_string(x) + ", " + std::to_string(y) + ") is " +
                              (is_finite(c) ? "negative" : "not finite"));
        }
      }
    }
    set.probes.push_back(std::move(probe));
  }
  if (set.probes.size() < 2)
    throw std::runtime_error(file + ": at least two probes are needed to span the region");
  const Vec3 region_ext = m.capture_region.extent();
  const Vec3 spread_ext = spread.extent();
  static constexpr const char* kAxes = "xyz";
  for (int k = 0; k < 3; ++k) {
    if (region_ext[k] > 0.0f && spread_ext[k] < 0.4f * region_ext[k]) {
      throw std::runtime_error(file + ": the probes do not span the capture region along " +
                               kAxes[k] + " (they cover " + std::to_string(spread_ext[k]) +
                               " m of " + std::to_string(region_ext[k]) + " m)");
    }
  }
  return set;
}

}  // namespace tilf::capture
