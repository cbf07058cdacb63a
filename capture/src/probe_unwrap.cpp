#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/render/json_reader.hpp>
#include <tilf/render/latlong.hpp>

#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <opencv2/core/optim.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include <tilf/capture/atomic_file.hpp>

#include <tilf/capture/sidecar_json.hpp>

namespace tilf::capture {
namespace {

constexpr int kEdgeRays = 256;        // radial lines of the sub-pixel circle fit
constexpr float kEdgeSearch = 0.15f;  // searched band: radius x (1 +- this)

cv::Mat image_mat(const Image& img) {
  // Rgb is three packed floats: the image's pixels viewed as a CV_32FC3 matrix (no copy).
  return cv::Mat(img.height, img.width, CV_32FC3, const_cast<Rgb*>(img.pixels.data()));
}

std::string circle_text(const PixelCircle& c) {
  return std::to_string(c.cx) + "," + std::to_string(c.cy) + "," + std::to_string(c.r);
}

cv::Mat luminance_mat(const Image& photo) {
  cv::Mat out(photo.height, photo.width, CV_32F);
  for (int y = 0; y < photo.height; ++y)
    for (int x = 0; x < photo.width; ++x)
      out.at<float>(y, x) = luminance(photo.at(x, y));
  return out;
}

float sample_bilinear(const cv::Mat& m, float x, float y) {
  const float fx = std::clamp(x, 0.0f, static_cast<float>(m.cols - 1));
  const float fy = std::clamp(y, 0.0f, static_cast<float>(m.rows - 1));
  const int x0 = std::min(static_cast<int>(fx), m.cols - 2 < 0 ? 0 : m.cols - 2);
  const int y0 = std::min(static_cast<int>(fy), m.rows - 2 < 0 ? 0 : m.rows - 2);
  const int x1 = std::min(x0 + 1, m.cols - 1), y1 = std::min(y0 + 1, m.rows - 1);
  const float tx = fx - static_cast<float>(x0), ty = fy - static_cast<float>(y0);
  return (1 - ty) * ((1 - tx) * m.at<float>(y0, x0) + tx * m.at<float>(y0, x1)) +
         ty * ((1 - tx) * m.at<float>(y1, x0) + tx * m.at<float>(y1, x1));
}

std::optional<cv::Vec3f> hough_circle(const cv::Mat& log_lum) {
  double lo = 0.0, hi = 0.0;
  cv::minMaxLoc(log_lum, &lo, &hi);
  cv::Mat gray;
  log_lum.convertTo(gray, CV_8U, hi > lo ? 255.0 / (hi - lo) : 1.0,
                    hi > lo ? -255.0 * lo / (hi - lo) : 0.0);
  cv::GaussianBlur(gray, gray, cv::Size(5, 5), 1.5);
  const int side = std::min(gray.cols, gray.rows);
  std::vector<cv::Vec3f> circles;
  cv::HoughCircles(gray, circles, cv::HOUGH_GRADIENT, 1.0, side, 60.0, 20.0,
                   static_cast<int>(0.15 * side), static_cast<int>(0.55 * side));
  if (circles.empty()) return std::nullopt;
  return circles.front();
}

// Where the log luminance rises fastest outwards along each radial line near the circle
// (parabolic sub-sample peak), in continuous pixel coordinates. The rim reflects what lies
// just behind the ball, dimmed by the coating's reflectance, so the ball's edge is a step up
// into the background; reflected edges inside the ball have either sign.
std::vector<cv::Point2f> edge_points(const cv::Mat& lum, const PixelCircle& c) {
  std::vector<cv::Point2f> pts;
  const float step = 0.25f;
  const int n = static_cast<int>(2.0f * kEdgeSearch * c.r / step) + 1;
  for (int k = 0; k < kEdgeRays; ++k) {
    const float a = 2.0f * kPi * static_cast<float>(k) / kEdgeRays;
    const float dx = std::cos(a), dy = std::sin(a);
    std::vector<float> profile(static_cast<std::size_t>(n));
    for (int i = 0; i < n; ++i) {
      const float r = c.r * (1.0f - kEdgeSearch) + step * static_cast<float>(i);
      profile[static_cast<std::size_t>(i)] =
          sample_bilinear(lum, c.cx + r * dx - 0.5f, c.cy + r * dy - 0.5f);
    }
    // The edge is where the profile crosses halfway between the ball's level just inside and
    // the background's just outside: unbiased for a blurred step, whatever its contrast.
    const auto level = [&](int from, int to) {
      float sum = 0.0f;
      for (int i = from; i < to; ++i)
        sum += profile[static_cast<std::size_t>(i)];
      return sum / static_cast<float>(to - from);
    };
    const int ends = std::max(2, n / 8);
    const float inside = level(0, ends), outside = level(n - ends, n);
    if (!(outside > 1.1f * inside)) continue;  // no step up into the background here
    const float mid = 0.5f * (inside + outside);
    int best = -1;
    float best_g = 0.0f;
    for (int i = 0; i + 1 < n; ++i) {
      const float lo = profile[static_cast<std::size_t>(i)],
                  hi = profile[static_cast<std::size_t>(i + 1)];
      if (lo <= mid && hi > mid && hi - lo > best_g) best_g = hi - lo, best = i;
    }
    if (best < 0) continue;
    const float frac = (mid - profile[static_cast<std::size_t>(best)]) / best_g;
    const float r = c.r * (1.0f - kEdgeSearch) + step * (static_cast<float>(best) + frac);
    pts.emplace_back(c.cx + r * dx, c.cy + r * dy);
  }
  return pts;
}

// Algebraic least-squares circle (Kasa): x^2 + y^2 + a x + b y + c = 0.
std::optional<PixelCircle> fit_circle(const std::vector<cv::Point2f>& pts) {
  if (pts.size() < 16) return std::nullopt;
  cv::Mat A(static_cast<int>(pts.size()), 3, CV_64F), rhs(static_cast<int>(pts.size()), 1, CV_64F);
  for (std::size_t i = 0; i < pts.size(); ++i) {
    const int r = static_cast<int>(i);
    A.at<double>(r, 0) = pts[i].x;
    A.at<double>(r, 1) = pts[i].y;
    A.at<double>(r, 2) = 1.0;
    rhs.at<double>(r) = -(pts[i].x * pts[i].x + pts[i].y * pts[i].y);
  }
  cv::Mat s;
  if (!cv::solve(A, rhs, s, cv::DECOMP_SVD)) return std::nullopt;
  const double cx = -0.5 * s.at<double>(0), cy = -0.5 * s.at<double>(1);
  const double r2 = cx * cx + cy * cy - s.at<double>(2);
  if (!(r2 > 0.0)) return std::nullopt;
  return PixelCircle{static_cast<float>(cx), static_cast<float>(cy),
                     static_cast<float>(std::sqrt(r2))};
}

// Drops edge points far from the fitted circle (a reflection's own edge, a lamp) and refits.
std::optional<PixelCircle> robust_fit(std::vector<cv::Point2f> pts) {
  std::optional<PixelCircle> c = fit_circle(pts);
  for (int pass = 0; pass < 2 && c; ++pass) {
    std::vector<float> res;
    for (const auto& p : pts)
      res.push_back(std::abs(std::hypot(p.x - c->cx, p.y - c->cy) - c->r));
    std::vector<float> sorted = res;
    std::nth_element(sorted.begin(), sorted.begin() + sorted.size() / 2, sorted.end());
    const float limit = 2.0f * sorted[sorted.size() / 2] + 0.5f;
    std::vector<cv::Point2f> kept;
    for (std::size_t i = 0; i < pts.size(); ++i)
      if (res[i] <= limit) kept.push_back(pts[i]);
    pts = std::move(kept);
    c = fit_circle(pts);
  }
  return c;
}

// ---- sub-pixel refinement: the rim as a pixel-area step between two smooth sides ----

// P(X + Y <= t) for X ~ U(-a/2, a/2), Y ~ U(-b/2, b/2): the fraction of a unit pixel on the
// inner side of a line at signed distance t from its centre, whose normal has |components| a, b.
double square_cover(double t, double a, double b) {
  if (a < b) std::swap(a, b);
  if (b < 1e-6) return std::clamp(t / a + 0.5, 0.0, 1.0);
  const double outer = 0.5 * (a + b), inner = 0.5 * (a - b);
  if (t <= -outer) return 0.0;
  if (t >= outer) return 1.0;
  if (t < -inner) return (t + outer) * (t + outer) / (2.0 * a * b);
  if (t > inner) return 1.0 - (outer - t) * (outer - t) / (2.0 * a * b);
  return (t + 0.5 * a) / a;
}

struct RimPixel {
  double x, y, value;  // pixel centre, continuous coordinates; linear luminance
};
using RimSector = std::vector<RimPixel>;

// The band around the rim: wide outside, where the background is smooth at a long lens's
// scale, narrow inside, where the ball squeezes everything behind it into a few pixels (half a
// pixel in is already 12 degrees of reflected room) and no smooth model holds further in.
constexpr int kRimSectors = 72;
constexpr double kRimOutside = 6.0, kRimInside = 1.5;  // pixels from the rough rim
constexpr double kRimKeep = 0.7;  // fraction of sectors kept: the best-fitting ones

// Pixels are grouped by angular sector around the rough circle and kept fixed while the circle
// moves, so that the cost is smooth in the circle's parameters.
std::vector<RimSector> rim_sectors(const cv::Mat& lum, const PixelCircle& c) {
  std::vector<RimSector> sectors(kRimSectors);
  const auto lo = [](float v) { return std::max(0, static_cast<int>(v - kRimOutside)); };
  const int x1 = std::min(lum.cols - 1, static_cast<int>(c.cx + c.r + kRimOutside));
  const int y1 = std::min(lum.rows - 1, static_cast<int>(c.cy + c.r + kRimOutside));
  for (int y = lo(c.cy - c.r); y <= y1; ++y) {
    for (int x = lo(c.cx - c.r); x <= x1; ++x) {
      const double px = x + 0.5, py = y + 0.5;
      const double s = std::hypot(px - c.cx, py - c.cy) - c.r;
      if (s > kRimOutside || s < -kRimInside) continue;
      const double a = std::atan2(py - c.cy, px - c.cx) + kPi;
      const int k = std::min(kRimSectors - 1, static_cast<int>(a / (2.0 * kPi) * kRimSectors));
      sectors[static_cast<std::size_t>(k)].push_back({px, py, lum.at<float>(y, x)});
    }
  }
  return sectors;
}

// One sector's pixels modelled as cover (a + b s) + (1 - cover) (c + d s), s the signed
// distance from the circle (cx, cy, r) = p: both sides linear across the band, blended by the
// pixel's area inside the circle. Returns the least-squares residual relative to the sector's
// level, so that a dim sector counts as much as one facing a lamp; a sector without contrast
// (the table's edge below the ball) fits any circle equally and does not pull.
double sector_cost(const RimSector& sector, const double* p) {
  if (sector.size() < 12) return 0.0;
  cv::Matx44d ata = cv::Matx44d::zeros();
  cv::Vec4d atb(0, 0, 0, 0);
  double btb = 0.0, level = 0.0;
  for (const RimPixel& q : sector) {
    const double dx = q.x - p[0], dy = q.y - p[1];
    const double d = std::max(1e-9, std::hypot(dx, dy));
    const double s = d - p[2];
    const double cover = square_cover(-s, std::abs(dx / d), std::abs(dy / d));
    const cv::Vec4d row(cover, cover * s, 1.0 - cover, (1.0 - cover) * s);
    ata += row * row.t();
    atb += row * q.value;
    btb += q.value * q.value;
    level += q.value;
  }
  level /= static_cast<double>(sector.size());
  cv::Vec4d fit;
  if (!cv::solve(ata, atb, fit, cv::DECOMP_CHOLESKY)) return 0.0;
  return std::max(0.0, btb - fit.dot(atb)) / std::max(1e-30, level * level);
}

// The sectors' costs under a Cauchy loss, log(1 + cost / scale): a sector that a reflected
// panel's edge crosses near the rim pulls less the worse it fits.
class RimStepCost final : public cv::MinProblemSolver::Function {
 public:
  RimStepCost(std::vector<RimSector> sectors, double scale)
      : sectors_(std::move(sectors)), scale_(scale) {}
  int getDims() const override { return 3; }
  double calc(const double* p) const override {
    double cost = 0.0;
    for (const RimSector& sector : sectors_)
      cost += std::log1p(sector_cost(sector, p) / scale_);
    return cost;
  }

 private:
  std::vector<RimSector> sectors_;
  double scale_;
};

// Drops the sectors that fit the step worst at the start (a lamp's or a panel's edge right at
// the rim): trimmed least squares, the rest under the Cauchy loss scaled by the median cost.
cv::Ptr<RimStepCost> rim_cost(const cv::Mat& lum, const PixelCircle& c) {
  std::vector<RimSector> sectors = rim_sectors(lum, c);
  const double p[3] = {c.cx, c.cy, c.r};
  std::vector<double> cost;
  for (const RimSector& s : sectors)
    cost.push_back(sector_cost(s, p));
  std::vector<double> sorted = cost;
  std::sort(sorted.begin(), sorted.end());
  const double median = sorted[sorted.size() / 2];
  const double limit =
      sorted[static_cast<std::size_t>(kRimKeep * static_cast<double>(sorted.size()))];
  std::vector<RimSector> kept;
  for (std::size_t i = 0; i < sectors.size(); ++i)
    if (cost[i] < limit) kept.push_back(std::move(sectors[i]));
  return cv::makePtr<RimStepCost>(std::move(kept), std::max(1e-12, median));
}

// Nelder-Mead (OpenCV's DownhillSolver) on the rim-step cost.
PixelCircle minimise_rim_cost(const cv::Mat& lum, const PixelCircle& start) {
  const cv::Ptr<cv::DownhillSolver> solver = cv::DownhillSolver::create(
      rim_cost(lum, start), cv::Mat(cv::Vec3d(0.5, 0.5, 0.5)),
      cv::TermCriteria(cv::TermCriteria::MAX_ITER + cv::TermCriteria::EPS, 400, 1e-7));
  cv::Mat x = (cv::Mat_<double>(1, 3) << start.cx, start.cy, start.r);
  solver->minimize(x);
  return {static_cast<float>(x.at<double>(0)), static_cast<float>(x.at<double>(1)),
          static_cast<float>(x.at<double>(2))};
}

// The band is cut around the circle it starts from, and the narrow inner side sees the true rim
// only when that circle is within about a pixel: re-cut and minimise again until it settles.
PixelCircle refine_by_rim_model(const cv::Mat& lum, const PixelCircle& start) {
  PixelCircle c = start;
  for (int pass = 0; pass < 5; ++pass) {
    const PixelCircle next = minimise_rim_cost(lum, c);
    const double moved = std::hypot(next.cx - c.cx, next.cy - c.cy) + std::abs(next.r - c.r);
    // A circle that ran off (no contrast anywhere) is no refinement.
    if (std::hypot(next.cx - start.cx, next.cy - start.cy) > kEdgeSearch * start.r ||
        std::abs(next.r - start.r) > kEdgeSearch * start.r)
      return start;
    c = next;
    if (moved < 0.02) break;
  }
  return c;
}

void check_spec(const UnwrapSpec& s, const std::string& name) {
  if (s.height <= 0 || s.width != 2 * s.height)
    throw std::invalid_argument(name + ": --res must be W x H with W = 2 H (got " +
                                std::to_string(s.width) + "x" + std::to_string(s.height) + ")");
  if (s.supersample < 1 || s.supersample > 8)
    throw std::invalid_argument(name + ": supersample must be in [1, 8]");
  if (!(s.fisheye_fov_deg > 0.0f) || s.fisheye_fov_deg > 360.0f)
    throw std::invalid_argument(name + ": --fisheye-fov must be in (0, 360] degrees");
  if (!(s.reflectance > 0.0f) || s.reflectance > 1.0f)
    throw std::invalid_argument(name + ": --ball-reflectance must be in (0, 1]");
  if (s.ball_distance != 0.0f && !(s.ball_distance > 1.0f))
    throw std::invalid_argument(name +
                                ": --ball-distance must be > 1 ball radius (0: orthographic)");
  if (!(s.blind_spot_deg >= 0.0f && s.blind_spot_deg < 180.0f) ||
      !(s.camera_cone_deg >= 0.0f && s.camera_cone_deg < 180.0f))
    throw std::invalid_argument(name + ": mask cones must be in [0, 180) degrees");
}

PixelCircle resolve_circle(const Image& photo, const UnwrapSpec& s, const std::string& name) {
  PixelCircle c;
  if (s.circle) {
    c = *s.circle;
  } else if (s.mapping == ProbeMapping::MirrorBall) {
    c = detect_ball(photo, name);
  } else {
    c = {0.5f * photo.width, 0.5f * photo.height, 0.5f * std::min(photo.width, photo.height)};
  }
  // A pixel of slack: a detected circle may graze the frame.
  const float slack = 1.0f;
  if (!(c.r > 1.0f) || c.cx - c.r < -slack || c.cy - c.r < -slack ||
      c.cx + c.r > static_cast<float>(photo.width) + slack ||
      c.cy + c.r > static_cast<float>(photo.height) + slack)
    throw std::invalid_argument(
        name + ": the " + (s.mapping == ProbeMapping::MirrorBall ? "ball" : "image circle") + " (" +
        circle_text(c) + ") does not fit inside the " + std::to_string(photo.width) + "x" +
        std::to_string(photo.height) + " image");
  return c;
}

// Where in the photograph (continuous pixel coordinates) room direction d is seen, if it is a
// valid measurement.
std::optional<Vec2> photo_point(const UnwrapSpec& s, const ViewFrame& v, const PixelCircle& c,
                                const Vec3& d) {
  std::optional<Vec2> q;
  if (s.mapping == ProbeMapping::MirrorBall) {
    const float cos_back = glm::dot(d, -v.forward);
    if (cos_back > std::cos(glm::radians(s.camera_cone_deg))) return std::nullopt;
    if (glm::dot(d, v.forward) > std::cos(glm::radians(s.blind_spot_deg))) return std::nullopt;
    q = s.ball_distance > 0.0f ? mirror_ball_point(v, d, s.ball_distance) : mirror_ball_point(v, d);
  } else {
    q = fisheye_point(v, d, glm::radians(s.fisheye_fov_deg));
  }
  if (!q || glm::dot(*q, *q) > 1.0f) return std::nullopt;
  return Vec2(c.cx + c.r * q->x, c.cy + c.r * q->y);
}

// The calibrated fisheye: every sample's direction within the field, in camera axes, projected
// in one cv::fisheye::projectPoints call; samples landing outside the photograph are invalid.
void project_fisheye(const FisheyeIntrinsics& in, const ViewFrame& v, float fov, const Image& photo,
                     cv::Mat& map_x, cv::Mat& map_y, std::vector<std::uint8_t>& ok) {
  const int W = map_x.cols, H = map_x.rows;
  std::vector<cv::Point3d> rays;
  std::vector<int> index;
  const float cos_limit = std::cos(0.5f * fov);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const Vec3 d = latlong_direction(Vec2((x + 0.5f) / W, (y + 0.5f) / H));
      if (fov < 2.0f * kPi && glm::dot(d, v.forward) < cos_limit) continue;
      rays.emplace_back(glm::dot(d, v.right), -glm::dot(d, v.up), glm::dot(d, v.forward));
      index.push_back(y * W + x);
    }
  }
  if (rays.empty()) return;
  const cv::Matx33d k(in.fx, 0.0, in.cx, 0.0, in.fy, in.cy, 0.0, 0.0, 1.0);
  const cv::Vec4d d(in.d[0], in.d[1], in.d[2], in.d[3]);
  std::vector<cv::Point2d> px;
  cv::fisheye::projectPoints(rays, px, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), k, d);
  for (std::size_t i = 0; i < px.size(); ++i) {
    // OpenCV's pixel centres are at integers, as remap's.
    if (!(px[i].x >= -0.5 && px[i].y >= -0.5 && px[i].x <= photo.width - 0.5 &&
          px[i].y <= photo.height - 0.5))
      continue;
    const int j = index[i];
    map_x.at<float>(j / W, j % W) = static_cast<float>(px[i].x);
    map_y.at<float>(j / W, j % W) = static_cast<float>(px[i].y);
    ok[static_cast<std::size_t>(j)] = 1;
  }
}

}  // namespace

ProbeMapping parse_probe_mapping(const std::string& text) {
  if (text == "mirror-ball") return ProbeMapping::MirrorBall;
  if (text == "fisheye") return ProbeMapping::Fisheye;
  throw std::invalid_argument("--mapping: '" + text + "' (expected mirror-ball or fisheye)");
}

PixelCircle detect_ball(const Image& photo, const std::string& name) {
  if (photo.width < 16 || photo.height < 16)
    throw std::runtime_error(name + ": image too small to find a ball in");
  // Hough on log luminance (a ball's edges are as strong in a dim room as in a bright one); the
  // sub-pixel fit on linear luminance, where a blurred step is steepest at the edge itself.
  const cv::Mat lum = luminance_mat(photo);
  cv::Mat log_lum;
  cv::log(cv::max(lum, 1e-6f), log_lum);
  const std::optional<cv::Vec3f> h = hough_circle(log_lum);
  if (!h)
    throw std::runtime_error(name +
                             ": no mirror ball found (crop the photograph around the ball, or "
                             "give it with --ball cx,cy,r)");
  const PixelCircle rough{(*h)[0] + 0.5f, (*h)[1] + 0.5f, (*h)[2]};
  const std::optional<PixelCircle> fine = robust_fit(edge_points(lum, rough));
  // The fit refines the Hough circle; one that wandered off (too few clean edges) does not.
  const bool fine_ok = fine && std::abs(fine->r - rough.r) < kEdgeSearch * rough.r &&
                       std::hypot(fine->cx - rough.cx, fine->cy - rough.cy) < kEdgeSearch * rough.r;
  return refine_by_rim_model(lum, fine_ok ? *fine : rough);
}

FisheyeIntrinsics read_fisheye_intrinsics(const std::filesystem::path& path) {
  namespace jr = json_reader;
  const nlohmann::json doc = detail::read_sidecar_json(path, "intrinsics");
  return detail::naming_file(path, [&] {
    const jr::JsonObject root(doc, "");
    root.allow({"K", "D"}, "fisheye intrinsics");
    const auto numbers = [](const nlohmann::json& v, const std::string& field, std::size_t n,
                            const std::string& what) {
      if (jr::read_array(v, field).size() != n) jr::fail(field, "expected " + what);
      std::vector<double> out;
      for (std::size_t i = 0; i < n; ++i)
        out.push_back(jr::read_double(v[i], jr::field_index(field, i)));
      return out;
    };
    const std::string k_shape = "a 3x3 camera matrix [[fx, 0, cx], [0, fy, cy], [0, 0, 1]]";
    if (jr::read_array(root.at("K"), "K").size() != 3) jr::fail("K", "expected " + k_shape);
    std::vector<std::vector<double>> k;
    for (std::size_t r = 0; r < 3; ++r)
      k.push_back(numbers(root.at("K")[r], jr::field_index("K", r), 3, "3 numbers"));
    FisheyeIntrinsics in{k[0][0], k[1][1], k[0][2], k[1][2], {}};
    if (!(in.fx > 0.0) || !(in.fy > 0.0)) jr::fail("K", "fx and fy must be > 0");
    const std::vector<double> d =
        numbers(root.at("D"), "D", 4, "the 4 fisheye coefficients [k1, k2, k3, k4]");
    std::copy(d.begin(), d.end(), in.d.begin());
    return in;
  });
}

UnwrappedProbe unwrap_probe(const Image& photo, const UnwrapSpec& s, const std::string& name) {
  check_spec(s, name);
  if (photo.width <= 0 || photo.height <= 0) throw std::invalid_argument(name + ": empty image");
  const ViewFrame view = ViewFrame::from(s.view_dir, s.up, "--view-dir/--up");
  UnwrappedProbe out;
  if (!(s.mapping == ProbeMapping::Fisheye && s.intrinsics))
    out.circle = resolve_circle(photo, s, name);
  const int k = s.supersample, W = s.width * k, H = s.height * k;
  cv::Mat map_x(H, W, CV_32F), map_y(H, W, CV_32F);
  std::vector<std::uint8_t> sample_ok(static_cast<std::size_t>(W) * H, 0);
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      const Vec3 d = latlong_direction(Vec2((x + 0.5f) / W, (y + 0.5f) / H));
      const std::optional<Vec2> p =
          s.intrinsics && s.mapping == ProbeMapping::Fisheye
              ? std::optional<Vec2>()  // project_fisheye fills these in, all at once
              : photo_point(s, view, out.circle, d);
      // OpenCV's remap puts pixel i's centre at i.
      map_x.at<float>(y, x) = p ? p->x - 0.5f : -1.0f;
      map_y.at<float>(y, x) = p ? p->y - 0.5f : -1.0f;
      sample_ok[static_cast<std::size_t>(y) * W + x] = p ? 1 : 0;
    }
  }
  if (s.mapping == ProbeMapping::Fisheye && s.intrinsics)
    project_fisheye(*s.intrinsics, view, glm::radians(s.fisheye_fov_deg), photo, map_x, map_y,
                    sample_ok);
  Image fine(W, H);
  cv::Mat fine_mat = image_mat(fine);
  cv::remap(image_mat(photo), fine_mat, map_x, map_y, cv::INTER_LINEAR, cv::BORDER_REPLICATE);
  out.image = box_downsample(fine, s.width, s.height);
  out.valid.assign(out.image.size(), 1);
  double valid_sa = 0.0;
  for (int y = 0; y < s.height; ++y) {
    for (int x = 0; x < s.width; ++x) {
      bool ok = true;
      for (int j = 0; j < k && ok; ++j)
        for (int i = 0; i < k && ok; ++i)
          ok = sample_ok[static_cast<std::size_t>(y * k + j) * W + (x * k + i)] != 0;
      const std::size_t p = static_cast<std::size_t>(y) * s.width + x;
      out.valid[p] = ok ? 1 : 0;
      out.image.pixels[p] = ok ? out.image.pixels[p] / s.reflectance : Rgb(0.0f);
      if (ok) valid_sa += latlong_pixel_solid_angle(y, s.width, s.height);
    }
  }
  out.valid_fraction = valid_sa / (4.0 * kPi);
  if (s.mapping == ProbeMapping::MirrorBall) {
    out.resolved_deg = mirror_ball_resolved_deg(out.circle.r, s.width);
    out.field_deg = 180.0 - s.blind_spot_deg;
  }
  return out;
}

std::string resolution_warning(const UnwrappedProbe& probe, const std::string& name) {
  if (probe.resolved_deg >= probe.field_deg) return "";
  const int w = probe.image.width;
  const auto whole = [](double v) { return std::to_string(static_cast<long>(std::lround(v))); };
  return name + ": a ball of radius " + whole(probe.circle.r) + " px resolves a " +
         std::to_string(w) + "x" + std::to_string(probe.image.height) + " probe only to " +
         whole(probe.resolved_deg) + "° from the camera, its valid field reaches " +
         whole(probe.field_deg) +
         "°: beyond, the probe blurs; photograph the ball at a radius of at least " +
         whole(std::ceil(mirror_ball_radius_needed(probe.field_deg, w))) +
         " px, or unwrap to a smaller --res";
}

UnwrappedProbe merge_unwrapped(const std::vector<UnwrappedProbe>& views) {
  if (views.empty()) throw std::invalid_argument("merge_unwrapped: no views");
  const Image& first = views.front().image;
  UnwrappedProbe out;
  out.image = Image(first.width, first.height);
  out.valid.assign(first.size(), 0);
  out.circle = views.front().circle;
  double valid_sa = 0.0;
  for (std::size_t p = 0; p < first.size(); ++p) {
    Rgb sum(0.0f);
    int n = 0;
    for (const UnwrappedProbe& v : views) {
      if (v.image.width != first.width || v.image.height != first.height)
        throw std::invalid_argument("merge_unwrapped: views of different sizes");
      if (v.valid[p] == 0) continue;
      sum += v.image.pixels[p];
      ++n;
    }
    if (n == 0) continue;
    out.image.pixels[p] = sum / static_cast<float>(n);
    out.valid[p] = 1;
    valid_sa +=
        latlong_pixel_solid_angle(static_cast<int>(p) / first.width, first.width, first.height);
  }
  out.valid_fraction = valid_sa / (4.0 * kPi);
  return out;
}

std::filesystem::path probe_mask_path(const std::filesystem::path& probe_image) {
  std::filesystem::path p = probe_image;
  return p.replace_extension(".mask.png");
}

void write_probe_mask(const std::filesystem::path& path, const std::vector<std::uint8_t>& valid,
                      int width, int height) {
  if (valid.size() != static_cast<std::size_t>(width) * height)
    throw std::invalid_argument(path.string() + ": mask size does not match " +
                                std::to_string(width) + "x" + std::to_string(height));
  cv::Mat m(height, width, CV_8U);
  for (std::size_t i = 0; i < valid.size(); ++i)
    m.at<std::uint8_t>(static_cast<int>(i)) = valid[i] != 0 ? 255 : 0;
  write_atomically(path, [&](const std::filesystem::path& tmp) {
    if (!cv::imwrite(tmp.string(), m))
      throw std::runtime_error(path.string() + ": cannot write the mask");
  });
}

std::vector<std::uint8_t> read_probe_mask(const std::filesystem::path& path, int width,
                                          int height) {
  const cv::Mat m = cv::imread(path.string(), cv::IMREAD_GRAYSCALE);
  if (m.empty()) throw std::runtime_error(path.string() + ": cannot read the mask");
  if (m.cols != width || m.rows != height)
    throw std::runtime_error(path.string() + ": mask is " + std::to_string(m.cols) + "x" +
                             std::to_string(m.rows) + ", its probe " + std::to_string(width) + "x" +
                             std::to_string(height));
  std::vector<std::uint8_t> valid(static_cast<std::size_t>(width) * height);
  for (std::size_t i = 0; i < valid.size(); ++i)
    valid[i] = m.at<std::uint8_t>(static_cast<int>(i)) >= 128 ? 1 : 0;
  return valid;
}

}  // namespace tilf::capture
