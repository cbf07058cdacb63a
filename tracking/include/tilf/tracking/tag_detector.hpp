#pragma once
// AprilTag detection on 8-bit grayscale images (libapriltag). Plain results, no hidden state
// beyond the detector's own configuration.
#include <tilf/render/math.hpp>

#include <array>
#include <cstdint>
#include <memory>
#include <span>
#include <string>
#include <vector>

namespace tilf::tracking {

// A view of 8-bit gray pixels; no copy is made (AprilTag reads it in place).
struct GrayView {
  int width = 0;
  int height = 0;
  int stride = 0;  // bytes per row
  const std::uint8_t* data = nullptr;
};

struct TagDetection {
  int id = -1;
  int hamming = 0;               // bits corrected
  float decision_margin = 0.0f;  // higher is more certain
  Vec2 center{0.0f};
  std::array<Vec2, 4>
      corners{};  // pixels, counter-clockwise around the tag as AprilTag orders them
};

struct TagDetectorOptions {
  std::string family = "tag36h11";
  float quad_decimate = 1.0f;
  float quad_sigma = 0.0f;
  int threads = 1;
  bool refine_edges = true;
  int max_hamming = 1;
};

class TagDetector {
 public:
  explicit TagDetector(const TagDetectorOptions& options = {});
  ~TagDetector();
  TagDetector(const TagDetector&) = delete;
  TagDetector& operator=(const TagDetector&) = delete;

  std::vector<TagDetection> detect(const GrayView& image) const;

  // The family's code for id, one byte per cell (0 black, 255 white), including the white
  // border. Used to draw markers into synthetic footage.
  struct Cells {
    int side = 0;  // cells per row and column
    std::vector<std::uint8_t> values;
  };
  Cells tag_cells(int id) const;
  int family_size() const;

 private:
  struct State;
  std::unique_ptr<State> state_;
};

std::vector<std::string> tag_families();
std::string apriltag_version();

}  // namespace tilf::tracking
