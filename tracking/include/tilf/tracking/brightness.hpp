#pragma once
// The light's brightness in the image: the mean radiance over a disc (the fixture's brightness
// patch, tracking_config.hpp) through the exposure model L = (v/255)^gamma / exposure. The
// intensity scale is that radiance over the reference radiance, times the reference intensity.
#include <tilf/tracking/tag_detector.hpp>

#include <glm/vec2.hpp>

#include <vector>

namespace tilf::tracking {

struct ExposureModel {
  double exposure = 1.0;
  double gamma = 1.0;
  // A measured response (tilf calibrate response): the relative exposure of each pixel level,
  // used instead of the gamma curve when set. Not owned.
  const std::vector<double>* inverse_response = nullptr;

  double radiance(int pixel_value) const;
};

struct PatchMeasurement {
  double radiance = 0.0;  // mean over the disc
  int pixels = 0;         // pixels whose centres fall in the disc (0: nothing measured)
  int saturated = 0;      // of those, how many read 255 (the mean is then a lower bound)
};

// Mean over the pixels whose centres lie within radius of centre (pixel coordinates as in
// camera_model.hpp); pixels outside the image are skipped.
PatchMeasurement measure_disc(const GrayView& image, const glm::dvec2& centre, double radius,
                              const ExposureModel& exposure);

}  // namespace tilf::tracking
