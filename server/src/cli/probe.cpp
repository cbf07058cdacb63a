// `tilf probe response|merge|unwrap`: real light probes from photographs (docs/capture.md):
// a camera's response curve, a linear HDR merge of a bracket, and a mirror ball or fisheye
// photograph unwrapped to a lat-long probe with its validity mask.
#include <spdlog/spdlog.h>
#include <tilf/capture/atomic_file.hpp>
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/hdr_file.hpp>
#include <tilf/capture/hdr_merge.hpp>
#include <tilf/capture/probe_unwrap.hpp>
#include <tilf/render/image_io.hpp>

#include <filesystem>
#include <sstream>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

namespace fs = std::filesystem;

struct BracketOptions {
  std::vector<std::string> images, times;
  std::string stack;
};

void add_bracket_options(CLI::App* cmd, BracketOptions& o) {
  cmd->add_option("--images", o.images, "Bracket frames A.png,B.png,... (8- or 16-bit)")
      ->delimiter(',');
  cmd->add_option("--exposure-times", o.times, "Their exposure times, 1/250,1/60,... (seconds)")
      ->delimiter(',');
  cmd->add_option("--stack", o.stack,
                  "A bracket sidecar (tilf-bracket JSON), or a folder holding bracket.json");
}

capture::Bracket bracket_of(const BracketOptions& o) {
  if (!o.stack.empty()) {
    if (!o.images.empty() || !o.times.empty())
      throw std::invalid_argument("--stack: give either --stack or --images/--exposure-times");
    const fs::path p =
        fs::is_directory(o.stack) ? fs::path(o.stack) / "bracket.json" : fs::path(o.stack);
    return capture::read_bracket_sidecar(p);
  }
  if (o.images.empty()) throw std::invalid_argument("--images (or --stack) is required");
  if (o.times.empty())
    throw std::invalid_argument("--exposure-times: missing (one time per --images file)");
  return capture::bracket_from_lists(o.images, o.times);
}

std::string percent(double f) {
  std::ostringstream s;
  s.precision(f < 0.01 ? 2 : 1);
  s << std::fixed << 100.0 * f << " %";
  return s.str();
}

// ---- response ----

struct ResponseOptions {
  BracketOptions bracket;
  std::string method = "debevec", out;
};

void run_response(const ResponseOptions& o) {
  const capture::CameraResponse r =
      capture::calibrate_response(bracket_of(o.bracket), capture::parse_response_method(o.method));
  capture::write_camera_response(o.out, r);
  spdlog::info("response ({}, {} levels) -> {}", r.method, r.levels(), o.out);
  spdlog::info(
      "fit: {} pixels seen by 2+ frames; their exposure estimates agree within {} "
      "(median), {} (95th percentile); curve {}",
      r.fit.pixels, percent(r.fit.median_spread), percent(r.fit.p95_spread),
      r.fit.monotonic ? "monotonic" : "NOT monotonic (a bracket too small or moving?)");
}

// ---- merge ----

struct MergeCliOptions {
  BracketOptions bracket;
  std::string response, out;
  bool align = false;
};

void run_merge(const MergeCliOptions& o) {
  std::optional<capture::CameraResponse> response;
  if (!o.response.empty()) response = capture::read_camera_response(o.response);
  capture::MergeOptions mo;
  mo.align = o.align;
  const capture::HdrImage hdr = capture::merge_bracket(bracket_of(o.bracket), response, mo);
  capture::write_atomically(o.out, [&](const fs::path& tmp) { write_exr(tmp, hdr.image); });
  const capture::MergeReport& r = hdr.report;
  spdlog::info("merged {} frames ({}x{}), response {} -> {}", r.frames.size(), hdr.image.width,
               hdr.image.height, r.response, o.out);
  for (const capture::FrameReport& f : r.frames) {
    spdlog::info("  {} ({:.6g} s): {} clipped, {} black{}", f.name, f.exposure_time,
                 percent(f.clipped), percent(f.black),
                 o.align ? fmt::format(", shifted {},{} px{}", f.shift_x, f.shift_y,
                                       f.aligned ? ""
                                                 : " (not aligned itself: median clipped "
                                                   "or black)")
                         : "");
  }
  spdlog::info("dynamic range recovered: {:.1f} stops", r.dynamic_range_stops);
  if (r.clipped_everywhere > 0.0)
    spdlog::warn(
        "{} of the pixels are clipped in every frame (a lamp?): their values are lower "
        "bounds; add a shorter exposure",
        percent(r.clipped_everywhere));
  if (r.black_everywhere > 0.0)
    spdlog::warn("{} of the pixels are black in every frame: add a longer exposure",
                 percent(r.black_everywhere));
}

// ---- unwrap ----

struct UnwrapOptions {
  std::vector<std::string> images;
  std::string mapping = "mirror-ball", view_dirs, ups = "0,1,0", res = "256x128", out;
  std::string balls = "auto";
  float fisheye_fov = 180.0f, blind_spot = 30.0f, camera_cone = 10.0f, reflectance = 1.0f;
  float ball_distance = 0.0f;
  std::string intrinsics;
};

std::vector<std::string> split(const std::string& text, char sep) {
  std::vector<std::string> parts;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, sep))
    parts.push_back(part);
  return parts;
}

// One value per image, or one for all: "a;b" for two images, "a" for any number.
std::string per_image(const std::vector<std::string>& values, std::size_t i, std::size_t n,
                      const std::string& option) {
  if (values.size() == 1) return values.front();
  if (values.size() != n)
    throw std::invalid_argument(option + ": " + std::to_string(values.size()) + " values for " +
                                std::to_string(n) + " images (separate them with ';')");
  return values[i];
}

std::optional<capture::PixelCircle> parse_ball(const std::string& text) {
  if (text == "auto") return std::nullopt;
  const Vec3 v = parse_point(text, "--ball (cx,cy,r in pixels, or auto)");
  return capture::PixelCircle{v.x, v.y, v.z};
}

void run_unwrap(const UnwrapOptions& o) {
  const auto dims = parse_dims(o.res, 2, "--res");
  const std::vector<std::string> views = split(o.view_dirs, ';'), ups = split(o.ups, ';'),
                                 balls = split(o.balls, ';');
  const std::size_t n = o.images.size();
  if (n == 0) throw std::invalid_argument("--image is required");
  std::vector<capture::UnwrappedProbe> unwrapped;
  for (std::size_t i = 0; i < n; ++i) {
    capture::UnwrapSpec s;
    s.mapping = capture::parse_probe_mapping(o.mapping);
    s.view_dir = parse_point(per_image(views, i, n, "--view-dir"), "--view-dir");
    s.up = parse_point(per_image(ups, i, n, "--up"), "--up");
    s.width = dims[0];
    s.height = dims[1];
    s.circle = parse_ball(per_image(balls, i, n, "--ball"));
    s.fisheye_fov_deg = o.fisheye_fov;
    s.blind_spot_deg = o.blind_spot;
    s.camera_cone_deg = o.camera_cone;
    s.reflectance = o.reflectance;
    s.ball_distance = o.ball_distance;
    if (!o.intrinsics.empty()) s.intrinsics = capture::read_fisheye_intrinsics(o.intrinsics);
    const Image photo = capture::read_hdr_file(o.images[i]);
    unwrapped.push_back(capture::unwrap_probe(photo, s, o.images[i]));
    const capture::PixelCircle& c = unwrapped.back().circle;
    if (const std::string w = capture::resolution_warning(unwrapped.back(), o.images[i]);
        !w.empty())
      spdlog::warn("{}", w);
    if (s.intrinsics && s.mapping == capture::ProbeMapping::Fisheye) {
      spdlog::info("{}: fisheye through {}; {} of the sphere valid", o.images[i], o.intrinsics,
                   percent(unwrapped.back().valid_fraction));
      continue;
    }
    spdlog::info("{}: {} circle at ({:.2f}, {:.2f}), r = {:.2f} px{}; {} of the sphere valid",
                 o.images[i], o.mapping, c.cx, c.cy, c.r, s.circle ? "" : " (detected)",
                 percent(unwrapped.back().valid_fraction));
  }
  const capture::UnwrappedProbe probe =
      n == 1 ? unwrapped.front() : capture::merge_unwrapped(unwrapped);
  const fs::path out(o.out);
  const fs::path mask = capture::probe_mask_path(out);
  capture::write_probe_mask(mask, probe.valid, probe.image.width, probe.image.height);
  capture::write_atomically(out, [&](const fs::path& tmp) { write_exr(tmp, probe.image); });
  spdlog::info("probe {}x{} -> {} (mask {}: {} of the sphere valid)", probe.image.width,
               probe.image.height, o.out, mask.string(), percent(probe.valid_fraction));
}

}  // namespace

void add_probe_command(CLI::App& app) {
  auto* probe = app.add_subcommand("probe", "Light probes from photographs");
  probe->require_subcommand(1);

  auto ro = std::make_shared<ResponseOptions>();
  auto* response = probe->add_subcommand("response", "Recover a camera's response curve");
  add_bracket_options(response, ro->bracket);
  response->add_option("--method", ro->method, "debevec|robertson")->capture_default_str();
  response->add_option("--out", ro->out, "Response JSON")->required();
  response->callback([ro] { run_response(*ro); });

  auto mo = std::make_shared<MergeCliOptions>();
  auto* merge = probe->add_subcommand("merge", "Merge a bracket into linear HDR (EXR)");
  add_bracket_options(merge, mo->bracket);
  merge->add_option("--response", mo->response, "Response JSON (tilf probe response)")
      ->check(CLI::ExistingFile);
  merge->add_flag("--align", mo->align, "Align the frames first (AlignMTB)");
  merge->add_option("--out", mo->out, "HDR EXR")->required();
  merge->callback([mo] { run_merge(*mo); });

  auto uo = std::make_shared<UnwrapOptions>();
  auto* unwrap = probe->add_subcommand("unwrap", "Unwrap a mirror ball or fisheye to lat-long");
  unwrap->add_option("--image", uo->images, "HDR photograph(s) A.exr[,B.exr] (.exr or .hdr)")
      ->delimiter(',')
      ->required();
  unwrap->add_option("--mapping", uo->mapping, "mirror-ball|fisheye")->capture_default_str();
  unwrap
      ->add_option("--view-dir", uo->view_dirs,
                   "Camera -> ball in room coordinates, x,y,z (two images: a;b)")
      ->required();
  unwrap->add_option("--up", uo->ups, "The photograph's up in room coordinates")
      ->capture_default_str();
  unwrap->add_option("--res", uo->res, "Probe resolution WxH (W = 2H)")->capture_default_str();
  unwrap->add_option("--ball", uo->balls, "Ball (fisheye: image circle) cx,cy,r px, or auto")
      ->capture_default_str();
  unwrap->add_option("--fisheye-fov", uo->fisheye_fov, "Fisheye field of view (degrees)")
      ->capture_default_str();
  unwrap
      ->add_option("--blind-spot", uo->blind_spot,
                   "Mirror ball: masked cone behind the ball (half-angle, degrees)")
      ->capture_default_str();
  unwrap
      ->add_option("--camera-cone", uo->camera_cone,
                   "Mirror ball: masked cone around the camera's reflection (degrees)")
      ->capture_default_str();
  unwrap->add_option("--ball-reflectance", uo->reflectance, "Mirror ball: coating reflectance")
      ->capture_default_str();
  unwrap
      ->add_option("--ball-distance", uo->ball_distance,
                   "Mirror ball: camera to ball centre in ball radii (perspective model); 0: "
                   "orthographic")
      ->capture_default_str();
  unwrap
      ->add_option("--intrinsics", uo->intrinsics,
                   "Fisheye: calibrated camera JSON {\"K\": 3x3, \"D\": [k1..k4]} (OpenCV's "
                   "fisheye model) instead of the equidistant image circle")
      ->check(CLI::ExistingFile);
  unwrap->add_option("--out", uo->out, "Probe EXR (the mask is written beside it, .mask.png)")
      ->required();
  unwrap->callback([uo] { run_unwrap(*uo); });
}

}  // namespace tilf::cli
