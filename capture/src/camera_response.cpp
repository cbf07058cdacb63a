#include <tilf/capture/camera_response.hpp>
#include <tilf/render/json_parse.hpp>

#include <opencv2/photo.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <tilf/capture/atomic_file.hpp>
#include "bracket_images.hpp"

namespace tilf::capture {
namespace {

constexpr const char* kResponseFormat = "tilf-camera-response";
constexpr int kResponseVersion = 1;
constexpr int kFitGrid = 48;  // sampled pixels per side for the fit report

cv::Mat response_curve(const BracketImages& b, ResponseMethod method) {
  cv::Mat times(static_cast<int>(b.times.size()), 1, CV_32F);
  for (std::size_t i = 0; i < b.times.size(); ++i)
    times.at<float>(static_cast<int>(i)) = static_cast<float>(b.times[i]);
  cv::Mat curve;
  if (method == ResponseMethod::Debevec) {
    // More samples than OpenCV's 70: a small bracket of a mostly dark room needs them to reach
    // the levels of its highlights.
    cv::createCalibrateDebevec(120, 50.0f, false)->process(b.frames, curve, times);
  } else {
    cv::createCalibrateRobertson()->process(b.frames, curve, times);
  }
  return curve;  // levels x 1, CV_32FC3 (BGR)
}

std::vector<Rgb> to_inverse(const cv::Mat& curve) {
  std::vector<Rgb> inv(static_cast<std::size_t>(curve.rows));
  for (int z = 0; z < curve.rows; ++z) {
    const cv::Vec3f v = curve.at<cv::Vec3f>(z);
    inv[static_cast<std::size_t>(z)] = Rgb(v[2], v[1], v[0]);
  }
  return inv;
}

double percentile(std::vector<double> v, double q) {
  if (v.empty()) return 0.0;
  const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

// The relative spread (standard deviation / mean) of each sampled pixel's exposure estimates
// inverse[z] / t over the frames that measured it.
ResponseFit measure_fit(const BracketImages& b, const std::vector<Rgb>& inverse) {
  ResponseFit fit;
  for (int c = 0; c < 3; ++c) {
    for (std::size_t z = 1; z < inverse.size(); ++z)
      if (inverse[z][c] < inverse[z - 1][c]) fit.monotonic = false;
  }
  const cv::Mat& first = b.frames.front();
  std::vector<double> spreads;
  for (int gy = 0; gy < kFitGrid; ++gy) {
    for (int gx = 0; gx < kFitGrid; ++gx) {
      const int x = (2 * gx + 1) * first.cols / (2 * kFitGrid);
      const int y = (2 * gy + 1) * first.rows / (2 * kFitGrid);
      bool counted = false;
      for (int c = 0; c < 3; ++c) {
        std::vector<double> e;
        for (std::size_t i = 0; i < b.frames.size(); ++i) {
          const int z = b.frames[i].at<cv::Vec3b>(y, x)[2 - c];
          if (is_clipped_level(z, 255.0) || is_black_level(z, 255.0)) continue;
          e.push_back(inverse[static_cast<std::size_t>(z)][c] / b.times[i]);
        }
        if (e.size() < 2) continue;
        double mean = 0.0, var = 0.0;
        for (const double v : e)
          mean += v / static_cast<double>(e.size());
        for (const double v : e)
          var += (v - mean) * (v - mean) / static_cast<double>(e.size());
        spreads.push_back(std::sqrt(var) / mean);
        counted = true;
      }
      if (counted) ++fit.pixels;
    }
  }
  fit.median_spread = percentile(spreads, 0.5);
  fit.p95_spread = percentile(spreads, 0.95);
  return fit;
}

[[noreturn]] void response_fail(const std::filesystem::path& path, const std::string& what) {
  throw std::runtime_error(path.string() + ": " + what);
}

}  // namespace

std::vector<Rgb> recover_inverse_response(const BracketImages& b, ResponseMethod method) {
  return to_inverse(response_curve(b, method));
}

ResponseMethod parse_response_method(const std::string& text) {
  if (text == "debevec") return ResponseMethod::Debevec;
  if (text == "robertson") return ResponseMethod::Robertson;
  throw std::invalid_argument("--method: '" + text + "' (expected debevec or robertson)");
}

CameraResponse calibrate_response(const Bracket& bracket, ResponseMethod method) {
  const BracketImages b = load_bracket_images(bracket);
  if (b.frames.front().depth() != CV_8U)
    throw std::invalid_argument(b.names.front() +
                                ": response recovery needs 8-bit frames (16-bit frames are "
                                "merged as linear, without a response)");
  CameraResponse r;
  r.method = method == ResponseMethod::Debevec ? "debevec" : "robertson";
  r.inverse = recover_inverse_response(b, method);
  r.fit = measure_fit(b, r.inverse);
  return r;
}

void write_camera_response(const std::filesystem::path& path, const CameraResponse& r) {
  nlohmann::json inverse = nlohmann::json::array();
  for (const Rgb& v : r.inverse)
    inverse.push_back({v.r, v.g, v.b});
  const nlohmann::json j = {{"format", kResponseFormat},
                            {"version", kResponseVersion},
                            {"method", r.method},
                            {"levels", r.levels()},
                            {"inverse", inverse},
                            {"fit",
                             {{"pixels", r.fit.pixels},
                              {"median_spread", r.fit.median_spread},
                              {"p95_spread", r.fit.p95_spread},
                              {"monotonic", r.fit.monotonic}}}};
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    std::ofstream out(tmp);
    out << j.dump(1) << "\n";
    if (!out) response_fail(path, "cannot write the response");
  });
}

CameraResponse read_camera_response(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) response_fail(path, "cannot open the camera response");
  nlohmann::json j;
  try {
    j = parse_json(std::string(std::istreambuf_iterator<char>(in), {}));
  } catch (const JsonError& e) {
    response_fail(path, std::string("not valid JSON: ") + e.what());
  }
  const auto text = [&](const char* key) {
    const auto it = j.find(key);
    return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
  };
  if (!j.is_object() || text("format") != kResponseFormat)
    response_fail(path, std::string("format: expected \"") + kResponseFormat + "\"");
  const auto version = j.find("version");
  if (version == j.end() || !version->is_number_integer() ||
      version->get<int>() != kResponseVersion)
    response_fail(path, "version: unsupported (expected 1)");
  CameraResponse r;
  r.method = text("method");
  const auto inverse = j.find("inverse");
  if (inverse == j.end() || !inverse->is_array() ||
      (inverse->size() != 256 && inverse->size() != 65536))
    response_fail(path, "inverse: expected 256 (8-bit) or 65536 (16-bit) entries");
  for (std::size_t z = 0; z < inverse->size(); ++z) {
    const nlohmann::json& e = (*inverse)[z];
    const std::string field = "inverse[" + std::to_string(z) + "]";
    if (!e.is_array() || e.size() != 3) response_fail(path, field + ": expected [r, g, b]");
    Rgb v;
    for (int c = 0; c < 3; ++c) {
      if (!e[c].is_number()) response_fail(path, field + ": expected numbers");
      v[c] = e[c].get<float>();
      if (!std::isfinite(v[c]) || v[c] < 0.0f)
        response_fail(path, field + ": not a finite value >= 0");
    }
    r.inverse.push_back(v);
  }
  return r;
}

}  // namespace tilf::capture
