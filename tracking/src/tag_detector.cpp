#include <tilf/tracking/tag_detector.hpp>

#include <apriltag/apriltag.h>
#include <apriltag/common/image_u8.h>
#include <apriltag/common/zarray.h>
#include <apriltag/tag16h5.h>
#include <apriltag/tag25h9.h>
#include <apriltag/tag36h11.h>
#include <apriltag/tagStandard41h12.h>

#include <stdexcept>

namespace tilf::tracking {

// A tag family's constructor and destructor (not file-local: TagDetector::State points at one).
struct FamilyOps {
  const char* name;
  apriltag_family_t* (*create)();
  void (*destroy)(apriltag_family_t*);
};

namespace {

constexpr FamilyOps kFamilies[] = {
    {"tag36h11", tag36h11_create, tag36h11_destroy},
    {"tag25h9", tag25h9_create, tag25h9_destroy},
    {"tag16h5", tag16h5_create, tag16h5_destroy},
    {"tagStandard41h12", tagStandard41h12_create, tagStandard41h12_destroy},
};

}  // namespace

struct TagDetector::State {
  const FamilyOps* ops = nullptr;
  apriltag_family_t* family = nullptr;
  apriltag_detector_t* detector = nullptr;
  ~State() {
    if (detector != nullptr) apriltag_detector_destroy(detector);
    if (family != nullptr) ops->destroy(family);
  }
};

TagDetector::TagDetector(const TagDetectorOptions& options) : state_(std::make_unique<State>()) {
  for (const auto& ops : kFamilies) {
    if (options.family == ops.name) state_->ops = &ops;
  }
  if (state_->ops == nullptr) {
    throw std::invalid_argument("tag family '" + options.family + "' is not supported");
  }
  state_->family = state_->ops->create();
  state_->detector = apriltag_detector_create();
  if (state_->family == nullptr || state_->detector == nullptr) {
    throw std::runtime_error("AprilTag: could not create the detector");
  }
  apriltag_detector_add_family_bits(state_->detector, state_->family, options.max_hamming);
  state_->detector->quad_decimate = options.quad_decimate;
  state_->detector->quad_sigma = options.quad_sigma;
  state_->detector->nthreads = options.threads;
  state_->detector->refine_edges = options.refine_edges;
}

TagDetector::~TagDetector() = default;

std::vector<TagDetection> TagDetector::detect(const GrayView& image) const {
  if (image.data == nullptr || image.width <= 0 || image.height <= 0 ||
      image.stride < image.width) {
    throw std::invalid_argument("TagDetector::detect: empty or malformed image view");
  }
  // AprilTag takes a non-const image but does not write to it.
  image_u8_t im{image.width, image.height, image.stride, const_cast<std::uint8_t*>(image.data)};
  zarray_t* found = apriltag_detector_detect(state_->detector, &im);
  std::vector<TagDetection> out;
  out.reserve(static_cast<std::size_t>(zarray_size(found)));
  for (int i = 0; i < zarray_size(found); ++i) {
    apriltag_detection_t* det = nullptr;
    zarray_get(found, i, &det);
    TagDetection d;
    d.id = det->id;
    d.hamming = det->hamming;
    d.decision_margin = det->decision_margin;
    d.center = Vec2(static_cast<float>(det->c[0]), static_cast<float>(det->c[1]));
    for (int k = 0; k < 4; ++k) {
      d.corners[k] = Vec2(static_cast<float>(det->p[k][0]), static_cast<float>(det->p[k][1]));
    }
    out.push_back(d);
  }
  apriltag_detections_destroy(found);
  return out;
}

TagDetector::Cells TagDetector::tag_cells(int id) const {
  if (id < 0 || id >= family_size()) {
    throw std::out_of_range("tag id " + std::to_string(id) + " is outside family " +
                            state_->ops->name);
  }
  image_u8_t* im = apriltag_to_image(state_->family, id);
  Cells cells;
  cells.side = im->width;
  cells.values.resize(static_cast<std::size_t>(im->width) * im->height);
  for (int y = 0; y < im->height; ++y) {
    for (int x = 0; x < im->width; ++x) {
      cells.values[static_cast<std::size_t>(y) * im->width + x] = im->buf[y * im->stride + x];
    }
  }
  image_u8_destroy(im);
  return cells;
}

int TagDetector::family_size() const {
  return static_cast<int>(state_->family->ncodes);
}

std::vector<std::string> tag_families() {
  std::vector<std::string> names;
  for (const auto& ops : kFamilies)
    names.emplace_back(ops.name);
  return names;
}

std::string apriltag_version() {
  return TILF_APRILTAG_VERSION;
}

}  // namespace tilf::tracking
