#include <tilf/tracking/brightness.hpp>

#include <algorithm>
#include <array>
#include <cmath>

namespace tilf::tracking {

double ExposureModel::radiance(int v) const {
  if (inverse_response != nullptr)
    return (*inverse_response)[static_cast<std::size_t>(v)] / exposure;
  const double x = static_cast<double>(v) / 255.0;
  return (gamma == 1.0 ? x : std::pow(x, gamma)) / exposure;
}

PatchMeasurement measure_disc(const GrayView& image, const glm::dvec2& centre, double radius,
                              const ExposureModel& exposure) {
  // One table per call: 256 pow()s are cheaper than one per pixel for large patches.
  std::array<double, 256> lut{};
  for (int v = 0; v < 256; ++v)
    lut[v] = exposure.radiance(v);
  PatchMeasurement m;
  if (!(radius > 0.0) || !std::isfinite(centre.x) || !std::isfinite(centre.y) ||
      centre.x + radius < 0.0 || centre.y + radius < 0.0 || centre.x - radius > image.width ||
      centre.y - radius > image.height) {
    return m;  // nothing of the disc is in the image
  }
  // Bounds clamped as doubles, so that a huge disc cannot overflow the int conversion.
  const auto bound = [](double v, int hi) {
    return static_cast<int>(std::clamp(v, 0.0, static_cast<double>(hi)));
  };
  const int x0 = bound(std::ceil(centre.x - radius), image.width - 1);
  const int x1 = bound(std::floor(centre.x + radius), image.width - 1);
  const int y0 = bound(std::ceil(centre.y - radius), image.height - 1);
  const int y1 = bound(std::floor(centre.y + radius), image.height - 1);
  double sum = 0.0;
  for (int y = y0; y <= y1; ++y) {
    for (int x = x0; x <= x1; ++x) {
      const double dx = x - centre.x, dy = y - centre.y;
      if (dx * dx + dy * dy > radius * radius) continue;
      const int v = image.data[static_cast<std::size_t>(y) * image.stride + x];
      sum += lut[v];
      ++m.pixels;
      if (v >= 255) ++m.saturated;
    }
  }
  if (m.pixels > 0) m.radiance = sum / m.pixels;
  return m;
}

}  // namespace tilf::tracking
