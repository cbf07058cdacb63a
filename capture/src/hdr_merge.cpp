#include <tilf/capture/hdr_merge.hpp>

#include <opencv2/imgproc.hpp>
#include <opencv2/photo.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "bracket_images.hpp"

namespace tilf::capture {
namespace {

// The inverse response as a lookup over the frames' levels, r, g, b.
std::vector<Rgb> linear_inverse(int levels) {
  std::vector<Rgb> inv(static_cast<std::size_t>(levels));
  for (int z = 0; z < levels; ++z)
    inv[static_cast<std::size_t>(z)] = Rgb(static_cast<float>(z) / static_cast<float>(levels - 1));
  return inv;
}

std::vector<Rgb> choose_inverse(const BracketImages& b,
                                const std::optional<CameraResponse>& response,
                                std::string& described) {
  const int levels = static_cast<int>(max_level(b.frames.front())) + 1;
  if (response) {
    if (response->levels() != levels)
      throw std::invalid_argument("--response: a curve of " + std::to_string(response->levels()) +
                                  " levels for frames of " + std::to_string(levels) + " levels (" +
                                  b.names.front() + ")");
    described = "given (" + response->method + ")";
    return response->inverse;
  }
  if (levels == 256) {
    described = "recovered from these frames (debevec)";
    return recover_inverse_response(b, ResponseMethod::Debevec);
  }
  described = "linear (16-bit frames)";
  return linear_inverse(levels);
}

cv::Mat gray8(const cv::Mat& m) {
  cv::Mat g;
  cv::cvtColor(m, g, cv::COLOR_BGR2GRAY);
  if (g.depth() == CV_16U) g.convertTo(g, CV_8U, 1.0 / 257.0);
  return g;
}

// A frame whose median level is clipped or black has a degenerate median threshold bitmap:
// MTB would return an arbitrary shift for it.
bool alignable(const cv::Mat& gray) {
  std::vector<unsigned char> v(gray.begin<unsigned char>(), gray.end<unsigned char>());
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2), v.end());
  const double median = v[v.size() / 2];
  return !is_clipped_level(median, 255.0) && !is_black_level(median, 255.0);
}

// Shifts every frame onto the middle exposure (median threshold bitmaps, Ward 2003), each
// through its neighbour towards the middle, since neighbours share the most unclipped
// pixels; shifts are limited to a sixteenth of the frame.
void align_frames(BracketImages& b, MergeReport& report) {
  const int side = std::min(b.frames.front().cols, b.frames.front().rows);
  int bits = 1;
  while (bits < 6 && (2 << bits) <= side / 16)
    ++bits;
  const auto mtb = cv::createAlignMTB(bits);
  const std::size_t ref = b.frames.size() / 2;
  std::vector<cv::Mat> gray;
  for (const cv::Mat& f : b.frames)
    gray.push_back(gray8(f));
  std::vector<cv::Point> shift(b.frames.size(), cv::Point(0, 0));
  const auto chain = [&](std::size_t i, std::size_t towards) {
    if (!alignable(gray[i]) || !alignable(gray[towards])) {
      shift[i] = shift[towards];
      report.frames[i].aligned = false;
      return;
    }
    shift[i] = shift[towards] + mtb->calculateShift(gray[towards], gray[i]);
  };
  for (std::size_t i = ref; i-- > 0;)
    chain(i, i + 1);
  for (std::size_t i = ref + 1; i < b.frames.size(); ++i)
    chain(i, i - 1);
  for (std::size_t i = 0; i < b.frames.size(); ++i) {
    if (shift[i] == cv::Point(0, 0)) continue;
    cv::Mat moved;
    mtb->shiftMat(b.frames[i], moved, shift[i]);
    b.frames[i] = moved;
    report.frames[i].shift_x = shift[i].x;
    report.frames[i].shift_y = shift[i].y;
  }
}

// The variance of one level's exposure estimate inverse[z], from the noise model and the
// quantisation step (the response's slope at z, squared, over 12).
std::vector<Rgb> level_variance(const std::vector<Rgb>& inv, const MergeOptions& o) {
  const Rgb top = inv.back();
  std::vector<Rgb> var(inv.size());
  for (std::size_t z = 0; z < inv.size(); ++z) {
    const Rgb lo = inv[z == 0 ? 0 : z - 1], hi = inv[std::min(z + 1, inv.size() - 1)];
    const float span = (z == 0 || z + 1 == inv.size()) ? 1.0f : 2.0f;
    for (int c = 0; c < 3; ++c) {
      const double step = (hi[c] - lo[c]) / span;
      const double scale = std::max(1e-30, static_cast<double>(top[c]));
      const double read = o.read_noise * scale;
      var[z][c] = static_cast<float>(step * step / 12.0 + read * read +
                                     o.shot_noise * scale * std::max(0.0f, inv[z][c]));
      var[z][c] = std::max(var[z][c], std::numeric_limits<float>::min());
    }
  }
  return var;
}

template <typename Pixel>
HdrImage merge_levels(const BracketImages& b, const std::vector<Rgb>& inv, const MergeOptions& o,
                      MergeReport report) {
  const int w = b.frames.front().cols, h = b.frames.front().rows;
  const double top = max_level(b.frames.front());
  const std::vector<Rgb> var = level_variance(inv, o);
  const std::size_t n = b.frames.size();
  const auto shortest =
      static_cast<std::size_t>(std::min_element(b.times.begin(), b.times.end()) - b.times.begin());
  const auto longest =
      static_cast<std::size_t>(std::max_element(b.times.begin(), b.times.end()) - b.times.begin());
  Image out(w, h);
  std::vector<std::size_t> clipped(n, 0), black(n, 0);
  std::size_t clipped_all = 0, black_all = 0;
  double lum_max = 0.0, lum_min = std::numeric_limits<double>::infinity();
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Rgb value(0.0f);
      bool any_clipped_all = false, any_black_all = false;
      std::vector<bool> frame_clipped(n, false), frame_black(n, false);
      for (int c = 0; c < 3; ++c) {
        double sum = 0.0, weight = 0.0;
        bool all_clipped = true;
        for (std::size_t i = 0; i < n; ++i) {
          const auto z = static_cast<std::size_t>(b.frames[i].at<Pixel>(y, x)[2 - c]);
          const bool is_clip = is_clipped_level(static_cast<double>(z), top);
          const bool is_black = is_black_level(static_cast<double>(z), top);
          frame_clipped[i] = frame_clipped[i] || is_clip;
          frame_black[i] = frame_black[i] || is_black;
          if (!is_clip) all_clipped = false;
          if (is_clip || is_black) continue;
          const double t = b.times[i];
          const double wgt = t * t / var[z][c];
          sum += wgt * inv[z][c] / t;
          weight += wgt;
        }
        if (weight > 0.0) {
          value[c] = static_cast<float>(sum / weight);
        } else if (all_clipped) {
          // Brighter than the shortest exposure can hold: its value is a lower bound.
          const auto z = static_cast<std::size_t>(b.frames[shortest].at<Pixel>(y, x)[2 - c]);
          value[c] = static_cast<float>(inv[z][c] / b.times[shortest]);
          any_clipped_all = true;
        } else {
          // Black (or black and clipped) everywhere: the longest exposure's level, near zero.
          const auto z = static_cast<std::size_t>(b.frames[longest].at<Pixel>(y, x)[2 - c]);
          value[c] = static_cast<float>(inv[z][c] / b.times[longest]);
          any_black_all = true;
        }
      }
      for (std::size_t i = 0; i < n; ++i) {
        clipped[i] += frame_clipped[i] ? 1 : 0;
        black[i] += frame_black[i] ? 1 : 0;
      }
      clipped_all += any_clipped_all ? 1 : 0;
      black_all += any_black_all ? 1 : 0;
      const double lum = luminance(value);
      if (!any_black_all && lum > 0.0) lum_min = std::min(lum_min, lum);
      lum_max = std::max(lum_max, lum);
      out.at(x, y) = value;
    }
  }
  const double npix = static_cast<double>(w) * h;
  for (std::size_t i = 0; i < n; ++i) {
    report.frames[i].clipped = static_cast<double>(clipped[i]) / npix;
    report.frames[i].black = static_cast<double>(black[i]) / npix;
  }
  report.clipped_everywhere = static_cast<double>(clipped_all) / npix;
  report.black_everywhere = static_cast<double>(black_all) / npix;
  report.dynamic_range_stops =
      std::isfinite(lum_min) && lum_max > 0.0 ? std::log2(lum_max / lum_min) : 0.0;
  return {std::move(out), std::move(report)};
}

HdrImage merge(BracketImages b, const std::optional<CameraResponse>& response,
               const MergeOptions& o) {
  MergeReport report;
  for (std::size_t i = 0; i < b.frames.size(); ++i)
    report.frames.push_back({b.names[i], b.times[i], 0.0, 0.0, 0, 0, true});
  const std::vector<Rgb> inv = choose_inverse(b, response, report.response);
  if (o.align) align_frames(b, report);
  if (b.frames.front().depth() == CV_16U)
    return merge_levels<cv::Vec3w>(b, inv, o, std::move(report));
  return merge_levels<cv::Vec3b>(b, inv, o, std::move(report));
}

}  // namespace

HdrImage merge_bracket(const Bracket& bracket, const std::optional<CameraResponse>& response,
                       const MergeOptions& options) {
  return merge(load_bracket_images(bracket), response, options);
}

HdrImage merge_frames(const std::vector<Frame>& frames, const std::vector<double>& times,
                      const std::optional<CameraResponse>& response, const MergeOptions& options) {
  return merge(bracket_from_frames(frames, times), response, options);
}

}  // namespace tilf::capture
