#include <tilf/capture/camera_response.hpp>
#include <tilf/render/json_reader.hpp>

#include <opencv2/photo.hpp>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/sidecar_json.hpp>
#include "bracket_images.hpp"

namespace tilf::capture {
namespace {

constexpr const char* kResponseFormat = "tilf-camera-response";
constexpr int kResponseVersion = 1;
constexpr int kFitGrid = 48;  // sampled pixels per side for the fit report

// ---- Debevec & Malik's least squares over (nearly) every pixel ----
// OpenCV's CalibrateDebevec solves for the curve and one log exposure per sample in one dense
// system, so it takes a hundred random samples; the curve then wiggles by 10-20 % between the
// levels the samples happen to hit. Each pixel's log exposure has a closed-form optimum given
// the curve, so it is eliminated (Schur complement) and the system keeps the 256 levels only,
// whatever the number of pixels.

constexpr int kCurveLevels = 256;
constexpr int kMaxCurvePixels = 40000;  // a grid over the frame, at most this many
constexpr int kNoiseRounds = 2;         // refits with weights from the measured noise
constexpr double kToeNoise = 0.2;       // sd of ln X below which the data set the curve

// The normal equations of sum_i sum_j w_ij^2 (g(z_ij) - ln E_i - ln t_j)^2 over g, with each
// ln E_i at its optimum: per pixel, H += diag(a) - a a^T / S and rhs += a (ln t) - a (a.ln t) / S
// on the levels it shows (a_j = w_ij^2, S = sum a_j).
struct CurveSystem {
  cv::Mat h = cv::Mat::zeros(kCurveLevels, kCurveLevels, CV_64F);
  cv::Mat rhs = cv::Mat::zeros(kCurveLevels, 1, CV_64F);
  double observations = 0.0;
};

void add_pixel(CurveSystem& sys, const std::vector<int>& z, const std::vector<double>& log_t,
               const std::vector<double>& weight) {
  std::vector<double> a(z.size());
  double sum_a = 0.0, sum_at = 0.0;
  int used = 0;
  for (std::size_t j = 0; j < z.size(); ++j) {
    a[j] = weight[static_cast<std::size_t>(z[j])];
    sum_a += a[j];
    sum_at += a[j] * log_t[j];
    used += a[j] > 0.0;
  }
  if (used < 2) return;  // one weighted observation says nothing about the curve
  for (std::size_t j = 0; j < z.size(); ++j) {
    sys.h.at<double>(z[j], z[j]) += a[j];
    sys.rhs.at<double>(z[j]) += a[j] * log_t[j] - a[j] * sum_at / sum_a;
    for (std::size_t k = 0; k < z.size(); ++k)
      sys.h.at<double>(z[j], z[k]) -= a[j] * a[k] / sum_a;
  }
  sys.observations += static_cast<double>(z.size());
}

// The data of one channel: visit(levels, log times) for every pixel of a grid seen unclipped
// and above black by two frames or more (one frame says nothing about the curve).
template <class Visit>
void for_each_sample(const BracketImages& b, int channel, const Visit& visit) {
  const cv::Mat& first = b.frames.front();
  const int stride =
      std::max(1, static_cast<int>(std::ceil(std::sqrt(static_cast<double>(first.total()) /
                                                       static_cast<double>(kMaxCurvePixels)))));
  std::vector<double> log_times;
  for (const double t : b.times)
    log_times.push_back(std::log(t));
  std::vector<int> z;
  std::vector<double> lt;
  for (int y = stride / 2; y < first.rows; y += stride) {
    for (int x = stride / 2; x < first.cols; x += stride) {
      z.clear();
      lt.clear();
      for (std::size_t i = 0; i < b.frames.size(); ++i) {
        const int level = b.frames[i].at<cv::Vec3b>(y, x)[2 - channel];
        if (is_clipped_level(level, 255.0) || is_black_level(level, 255.0)) continue;
        z.push_back(level);
        lt.push_back(log_times[i]);
      }
      if (z.size() >= 2) visit(z, lt);
    }
  }
}

CurveSystem curve_system(const BracketImages& b, int channel, const std::vector<double>& weight) {
  CurveSystem sys;
  for_each_sample(b, channel, [&](const std::vector<int>& z, const std::vector<double>& lt) {
    add_pixel(sys, z, lt, weight);
  });
  return sys;
}

// The curve's shape: g(z) = a ln p + sum_k c_k p^k, p = z / 255: a power law at the toe (gamma,
// or sRGB's linear segment) and a smooth shoulder. A bracket of exposures in one ratio r cannot
// tell g from g plus any function periodic in ln exposure with period ln r (every pixel's
// estimates shift together, absorbed into its ln E); a free curve picks up such 10-20 %
// wiggles, which a few smooth basis functions cannot represent. Degree 4, not 5: each term more
// is room for part of such a wiggle (the committed bracket's curve: 3.8 % off over levels
// 32..240 at degree 4, 7.2 % at 5, once the noise weights and the toe below stand).
constexpr int kCurveDegree = 4;
std::vector<double> curve_basis(int z) {
  const double p = (static_cast<double>(z) + 0.5) / kCurveLevels;
  std::vector<double> f{std::log(p)};
  for (int k = 1; k <= kCurveDegree; ++k)
    f.push_back(std::pow(p, k));
  return f;
}

// Solves for the basis coefficients (g's constant is free: every ln E absorbs it) and returns
// exp(g) normalised to 1 at mid grey, the inverse response.
std::vector<double> solve_curve(const CurveSystem& sys) {
  const int n = kCurveDegree + 1;
  cv::Mat basis(kCurveLevels, n, CV_64F);
  for (int z = 0; z < kCurveLevels; ++z) {
    const std::vector<double> f = curve_basis(z);
    for (int k = 0; k < n; ++k)
      basis.at<double>(z, k) = f[static_cast<std::size_t>(k)];
  }
  const cv::Mat h = basis.t() * sys.h * basis, rhs = basis.t() * sys.rhs;
  cv::Mat theta;
  cv::solve(h, rhs, theta, cv::DECOMP_SVD);
  const cv::Mat g = basis * theta;
  const int mid = kCurveLevels / 2;
  std::vector<double> inv(kCurveLevels);
  for (int z = 0; z < kCurveLevels; ++z)
    inv[static_cast<std::size_t>(z)] = std::exp(g.at<double>(z) - g.at<double>(mid));
  return inv;
}

// g'(z) = d ln X / dz of an inverse response, by central differences.
std::vector<double> log_slope(const std::vector<double>& inv) {
  std::vector<double> out(kCurveLevels);
  for (int z = 0; z < kCurveLevels; ++z) {
    const int lo = std::max(0, z - 1), hi = std::min(kCurveLevels - 1, z + 1);
    out[static_cast<std::size_t>(z)] = (std::log(inv[static_cast<std::size_t>(hi)]) -
                                        std::log(inv[static_cast<std::size_t>(lo)])) /
                                       static_cast<double>(hi - lo);
  }
  return out;
}

// The variance of ln X that one observation at level z carries, measured: each observation's
// squared residual under the curve inv (its pixel's ln E at the optimum for `weight`), over
// its expected share 1 - a_j / S (the pixel's ln E absorbs the rest), fitted over the levels
// with the sensor's noise model, photon noise p / X, read noise r / X^2 and the quantisation
// step q g'(z)^2 (X relative to the top level; p, r, q >= 0). The model, not each level's own
// scatter, since few pixels land on some levels; a noise floor the model ignores would make
// the dark toe, where noise is larger than the signal and black clipping biases what is left,
// pull the curve as hard as the mid-tones do.
std::vector<double> noise_variance(const BracketImages& b, int channel,
                                   const std::vector<double>& weight,
                                   const std::vector<double>& inv) {
  std::vector<double> g(kCurveLevels), sq(kCurveLevels, 0.0), n(kCurveLevels, 0.0);
  for (int z = 0; z < kCurveLevels; ++z)
    g[static_cast<std::size_t>(z)] = std::log(inv[static_cast<std::size_t>(z)]);
  for_each_sample(b, channel, [&](const std::vector<int>& z, const std::vector<double>& lt) {
    double sum_a = 0.0, sum_ae = 0.0;
    for (std::size_t j = 0; j < z.size(); ++j) {
      const double a = weight[static_cast<std::size_t>(z[j])];
      sum_a += a;
      sum_ae += a * (g[static_cast<std::size_t>(z[j])] - lt[j]);
    }
    if (!(sum_a > 0.0)) return;  // only levels left out: no exposure estimate to compare with
    const double log_e = sum_ae / sum_a;
    for (std::size_t j = 0; j < z.size(); ++j) {
      const auto level = static_cast<std::size_t>(z[j]);
      const double r = g[level] - lt[j] - log_e;
      const double share = std::max(0.05, 1.0 - weight[level] / sum_a);
      sq[level] += r * r / share;
      n[level] += 1.0;
    }
  });
  const std::vector<double> slope = log_slope(inv);
  const double top = inv[kCurveLevels - 1];
  // Weighted least squares of the levels' mean squares on the three terms, relative error
  // (each level's weight n / v^2); a negative coefficient drops its term.
  std::array<bool, 3> use{true, true, true};
  std::array<double, 3> coef{};
  const auto terms = [&](std::size_t z) {
    const double x = inv[z] / top;
    return std::array<double, 3>{1.0 / x, 1.0 / (x * x), slope[z] * slope[z]};
  };
  for (int attempt = 0; attempt < 3; ++attempt) {
    cv::Mat a = cv::Mat::zeros(3, 3, CV_64F), rhs = cv::Mat::zeros(3, 1, CV_64F);
    for (std::size_t z = 0; z < static_cast<std::size_t>(kCurveLevels); ++z) {
      if (n[z] < 2.0) continue;
      const double v = sq[z] / n[z];
      if (!(v > 0.0)) continue;
      const double w = n[z] / (v * v);
      const std::array<double, 3> f = terms(z);
      for (int i = 0; i < 3; ++i) {
        if (!use[i]) continue;
        rhs.at<double>(i) += w * f[i] * v;
        for (int k = 0; k < 3; ++k)
          if (use[k]) a.at<double>(i, k) += w * f[i] * f[k];
      }
    }
    for (int i = 0; i < 3; ++i)
      if (!use[i]) a.at<double>(i, i) = 1.0;
    cv::Mat c;
    cv::solve(a, rhs, c, cv::DECOMP_SVD);
    bool negative = false;
    for (int i = 0; i < 3; ++i) {
      coef[static_cast<std::size_t>(i)] = use[i] ? c.at<double>(i) : 0.0;
      if (use[i] && coef[static_cast<std::size_t>(i)] < 0.0) use[i] = false, negative = true;
    }
    if (!negative) break;
  }
  std::vector<double> var(kCurveLevels);
  for (std::size_t z = 0; z < static_cast<std::size_t>(kCurveLevels); ++z) {
    const std::array<double, 3> f = terms(z);
    var[z] = std::max(coef[0], 0.0) * f[0] + std::max(coef[1], 0.0) * f[1] +
             std::max(coef[2], 0.0) * f[2];
  }
  return var;
}

// Below the level where the noise of ln X exceeds kToeNoise, the pixels that land on a level are
// not centred on its exposure: noise as large as the signal regresses them towards the scene's
// common values (and black clipping keeps only the bright draws), so the data make the toe
// flatter than the camera's (a recovered level 10 read 5x the true exposure on the committed
// bracket). A camera's curve near black is a power law (its gamma): below that level the curve
// continues as the power law it follows there, exponent d ln X / d ln z at the level.
void continue_toe(std::vector<double>& inv, const std::vector<double>& var) {
  const double limit = kToeNoise;
  int z0 = kCurveLevels / 2;
  while (z0 > 1 && var[static_cast<std::size_t>(z0 - 1)] <= limit * limit)
    --z0;
  if (z0 <= 1) return;      // quiet down to black: the fit stands
  constexpr int kSpan = 4;  // levels over which the toe's exponent is measured
  const auto at = [&](int z) { return static_cast<std::size_t>(z); };
  const double exponent =
      std::log(inv[at(z0 + kSpan)] / inv[at(z0)]) / std::log((z0 + kSpan + 0.5) / (z0 + 0.5));
  if (!(exponent > 0.0) || !std::isfinite(exponent)) return;
  for (int z = 0; z < z0; ++z)
    inv[at(z)] = inv[at(z0)] * std::pow((z + 0.5) / (z0 + 0.5), exponent);
}

// Each observation weighted by the inverse variance of ln X it gives. First for a level's
// noise of about constant size: 1 / g'(z)^2, from a fit with equal weights. Near the top of a
// gamma-like curve a level pins ln X down finely (g' ~ gamma / z), and the longest unclipped
// exposure, which the merge trusts most, lives there; Debevec's hat weight would neglect it.
// Then by the noise measured around that curve (noise_variance): in the dark toe, photon and
// read noise far exceed the level's step, and those observations count for what they hold.
std::vector<double> fit_curve(const BracketImages& b, int channel) {
  std::vector<double> weight(kCurveLevels, 1.0);
  std::vector<double> inv = solve_curve(curve_system(b, channel, weight));
  const std::vector<double> slope = log_slope(inv);
  for (int z = 0; z < kCurveLevels; ++z)
    weight[static_cast<std::size_t>(z)] =
        1.0 /
        std::max(1e-6, slope[static_cast<std::size_t>(z)] * slope[static_cast<std::size_t>(z)]);
  inv = solve_curve(curve_system(b, channel, weight));
  for (int round = 0; round < kNoiseRounds; ++round) {
    const std::vector<double> var = noise_variance(b, channel, weight, inv);
    double largest = 0.0;
    for (const double v : var)
      largest = std::max(largest, v);
    if (!(largest > 0.0)) break;  // a noiseless bracket: the slope weights stand
    for (std::size_t z = 0; z < static_cast<std::size_t>(kCurveLevels); ++z)
      weight[z] = 1.0 / std::max(var[z], 1e-9 * largest);
    inv = solve_curve(curve_system(b, channel, weight));
  }
  continue_toe(inv, noise_variance(b, channel, weight, inv));
  return inv;
}

cv::Mat response_curve(const BracketImages& b, ResponseMethod method) {
  cv::Mat curve(kCurveLevels, 1, CV_32FC3);
  if (method == ResponseMethod::Debevec) {
    for (int c = 0; c < 3; ++c) {
      const std::vector<double> inv = fit_curve(b, c);
      for (int z = 0; z < kCurveLevels; ++z)
        curve.at<cv::Vec3f>(z)[2 - c] = static_cast<float>(inv[static_cast<std::size_t>(z)]);
    }
    return curve;
  }
  cv::Mat times(static_cast<int>(b.times.size()), 1, CV_32F);
  for (std::size_t i = 0; i < b.times.size(); ++i)
    times.at<float>(static_cast<int>(i)) = static_cast<float>(b.times[i]);
  cv::createCalibrateRobertson()->process(b.frames, curve, times);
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

namespace {

CameraResponse calibrate_response(const BracketImages& b, ResponseMethod method) {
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

}  // namespace

CameraResponse calibrate_response(const Bracket& bracket, ResponseMethod method) {
  return calibrate_response(load_bracket_images(bracket), method);
}

CameraResponse calibrate_response(const std::vector<Frame>& frames,
                                  const std::vector<double>& times, ResponseMethod method) {
  return calibrate_response(bracket_from_frames(frames, times), method);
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
  const nlohmann::json j = detail::read_sidecar_json(path, "camera response");
  return detail::naming_file(path, [&] {
    using json_reader::fail;
    const json_reader::JsonObject root(j, "");
    detail::check_sidecar_format(root, kResponseFormat, kResponseVersion);
    CameraResponse r;
    r.method = root.string_or("method", "");
    const nlohmann::json& inverse = root.array("inverse");
    if (inverse.size() != 256 && inverse.size() != 65536)
      fail("inverse", "expected 256 (8-bit) or 65536 (16-bit) entries");
    r.inverse.reserve(inverse.size());
    for (std::size_t z = 0; z < inverse.size(); ++z) {
      r.inverse.push_back(json_reader::read_vec3(inverse[z], json_reader::field_index("inverse", z),
                                                 json_reader::kNonNegative));
    }
    return r;
  });
}

}  // namespace tilf::capture
