// `tilf capture synth`: path-traced light probes on a grid over the capture region, or at one
// point; with --photos, what a camera would photograph there instead (a bracket of a mirror
// ball or through a fisheye, docs/capture.md).
#include <spdlog/spdlog.h>
#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/probe_session.hpp>
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/tracking/tag_locator.hpp>

#include <algorithm>
#include <charconv>
#include <chrono>
#include <fstream>
#include <sstream>

#include "commands.hpp"
#include "scene_setup.hpp"

namespace tilf::cli {
namespace {

struct SynthOptions {
  std::string scene, state, out;
  std::string grid = "6x2x6";
  std::string res = "64x32";
  std::string at;
  int spp = 64;
  std::uint64_t seed = 1;
  // --photos
  std::string photos;  // "", "mirror-ball", "fisheye"
  std::string view_dir = "0,0,-1", up = "0,1,0";
  std::string bracket = "-4,-2,0,2,4";
  std::string exposure = "auto";
  int photo_size = 384;
  float ball_radius = 0.05f, distance = 1.5f, reflectance = 1.0f, fisheye_fov = 190.0f;
};

std::vector<double> parse_evs(const std::string& text) {
  std::vector<double> evs;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    try {
      std::size_t used = 0;
      evs.push_back(std::stod(part, &used));
      if (used != part.size()) throw std::invalid_argument(part);
    } catch (const std::exception&) {
      throw std::invalid_argument("--bracket: '" + part + "' is not a number of stops");
    }
  }
  if (evs.size() < 2) throw std::invalid_argument("--bracket: at least two exposures (EV list)");
  return evs;
}

// A bracket of photographs as a camera at --at would take them, with the simulated camera's
// true response and the shot's geometry beside them.
void run_photos(const SynthOptions& o, const PathTracer& tracer) {
  if (o.at.empty()) throw std::invalid_argument("--photos needs --at x,y,z (the probe position)");
  const Vec3 at = parse_point(o.at, "--at");
  const Vec3 view = parse_point(o.view_dir, "--view-dir"), up = parse_point(o.up, "--up");
  const capture::SensorModel sensor;
  Image radiance;
  nlohmann::json shot = {{"mapping", o.photos},
                         {"position", {at.x, at.y, at.z}},
                         {"view_dir", {view.x, view.y, view.z}},
                         {"up", {up.x, up.y, up.z}}};
  if (o.photos == "mirror-ball") {
    capture::MirrorBallShot s;
    s.centre = at;
    s.radius = o.ball_radius;
    s.view_dir = view;
    s.up = up;
    s.distance = o.distance;
    s.reflectance = o.reflectance;
    s.size = o.photo_size;
    s.spp = o.spp;
    s.seed = o.seed;
    radiance = capture::render_mirror_ball(tracer, s);
    const capture::PixelCircle c = capture::ball_circle(s);
    shot["ball"] = {c.cx, c.cy, c.r};
    shot["reflectance"] = o.reflectance;
  } else if (o.photos == "fisheye") {
    capture::FisheyeShot s;
    s.position = at;
    s.view_dir = view;
    s.up = up;
    s.fov_deg = o.fisheye_fov;
    s.size = o.photo_size;
    s.spp = o.spp;
    s.seed = o.seed;
    radiance = capture::render_fisheye(tracer, s);
    shot["fisheye_fov_deg"] = o.fisheye_fov;
  } else {
    throw std::invalid_argument("--photos: '" + o.photos + "' (expected mirror-ball or fisheye)");
  }
  std::vector<float> lum;
  for (const Rgb& c : radiance.pixels)
    lum.push_back(luminance(c));
  std::sort(lum.begin(), lum.end());
  spdlog::info(
      "radiance at the sensor: luminance min {:.3g}, median {:.3g}, 99th percentile "
      "{:.3g}, max {:.3g}",
      lum.front(), lum[lum.size() / 2], lum[lum.size() * 99 / 100], lum.back());
  const double t0 = o.exposure == "auto" ? capture::metered_exposure(radiance, sensor)
                                         : capture::parse_exposure_time(o.exposure, "--exposure");
  const auto times = capture::bracket_times(t0, parse_evs(o.bracket));
  const std::filesystem::path out(o.out);
  const capture::Bracket b =
      capture::write_simulated_bracket(radiance, times, sensor, o.seed, out, "photo");
  capture::write_camera_response(out / "camera-response.json", capture::simulated_response(sensor));
  std::ofstream(out / "shot.json") << shot.dump(2) << "\n";
  spdlog::info(
      "{} bracket of {} frames ({}x{}, 0 EV = {:.6f} s) -> {}/bracket.json; the "
      "simulated camera's response: {}/camera-response.json; geometry: {}/shot.json",
      o.photos, b.frames.size(), o.photo_size, o.photo_size, t0, o.out, o.out, o.out);
}

void run_synth(const SynthOptions& o) {
  const auto dims = parse_dims(o.res, 2, "--res");
  capture::ProbeSettings settings{dims[0], dims[1], o.spp, o.seed};
  const EmbreeDevice device;
  Scene scene = load_scene_and_state(
      o.scene, o.state.empty() ? std::nullopt : std::optional<std::filesystem::path>(o.state));
  capture::ProbeManifest manifest;
  manifest.scene = scene.name;
  manifest.scene_hash = scene.source_hash;
  manifest.capture_region = scene.capture_region;
  manifest.light_state = to_json(current_light_state(scene));
  std::vector<Vec3> positions;
  if (!o.photos.empty()) {
    // run_photos reads --at itself.
  } else if (!o.at.empty()) {
    positions.push_back(parse_point(o.at, "--at"));
  } else {
    const auto g = parse_dims(o.grid, 3, "--grid");
    positions = capture::probe_grid(scene.capture_region, {g[0], g[1], g[2]});
  }
  const RenderScene rs(device, std::move(scene));
  const BlackIncidentLight black;
  const PathTracer tracer(rs, black);
  if (!o.photos.empty()) return run_photos(o, tracer);
  const auto t0 = std::chrono::steady_clock::now();
  Progress progress;
  settings.progress = &progress;
  {
    const ProgressLine line("capture synth", "samples", progress);
    capture::capture_probes(tracer, positions, settings, std::move(manifest), o.out);
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info(
      "captured {} probes of {}x{} at {} spp in {:.2f} s ({:.3f} s/probe) -> {}/probes.json",
      positions.size(), settings.width, settings.height, settings.spp, secs,
      secs / positions.size(), o.out);
}

// ---- tilf capture probes ----

struct SessionOptions {
  std::string source, at, bracket = "-4,-2,0,2,4", response, scene, out, exposure;
  std::optional<double> gain;
  // --pose tag:ID: the tracker camera's frames and config, the tag's size and the ball's
  // centre in the tag's frame.
  std::string pose, tracking, tracker, tag_offset = "0,0,0";
  double tag_size = 0.0;
  int tracker_frames = 5;
  std::size_t probe_count = 1;
  std::string mapping = "mirror-ball", view_dir, up = "0,1,0", ball = "auto", res = "128x64";
  bool align = false;
  float ball_distance = 0.0f, reflectance = 1.0f, fisheye_fov = 180.0f;
};

std::vector<Vec3> parse_positions(const std::string& text) {
  std::vector<Vec3> out;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ';'))
    out.push_back(parse_point(part, "--at (x,y,z;x,y,z;...)"));
  return out;
}

void run_session(const SessionOptions& o) {
  capture::ProbeSessionSpec spec;
  std::unique_ptr<capture::FrameSource> tracker;
  tracking::TrackingConfig tracking_config;
  if (o.pose.empty()) {
    if (o.at.empty())
      throw std::invalid_argument("capture probes: --at or --pose tag:ID is needed");
    spec.positions = parse_positions(o.at);
  } else {
    if (!o.at.empty())
      throw std::invalid_argument("capture probes: --at and --pose exclude each other");
    if (o.pose.rfind("tag:", 0) != 0)
      throw std::invalid_argument("--pose must be tag:ID (an AprilTag on the probe stand)");
    const std::string id_text = o.pose.substr(4);
    int id = -1;
    const auto [end, ec] = std::from_chars(id_text.data(), id_text.data() + id_text.size(), id);
    if (ec != std::errc() || end != id_text.data() + id_text.size() || id < 0 || id > 65535)
      throw std::invalid_argument("--pose tag:ID: '" + id_text + "' is not a tag id (0-65535)");
    if (o.tracking.empty() || o.tracker.empty())
      throw std::invalid_argument(
          "--pose tag:ID needs --tracking (the tracker camera's config) "
          "and --tracker (its frame source)");
    tracking_config = tracking::load_tracking_config(o.tracking);
    tracker = capture::open_frame_source(o.tracker);
    const Vec3 offset = parse_point(o.tag_offset, "--tag-offset");
    spec.probe_count = o.probe_count;
    spec.position_of = [&, id, offset](std::size_t) {
      std::vector<capture::Frame> frames;
      while (static_cast<int>(frames.size()) < o.tracker_frames) {
        std::optional<capture::Frame> f = tracker->next();
        if (!f) break;
        frames.push_back(std::move(*f));
      }
      if (frames.empty()) throw std::runtime_error(o.tracker + ": the tracker source ended");
      const tracking::TagLocation loc =
          tracking::locate_tag(tracking_config, frames, id, o.tag_size, offset);
      spdlog::info(
          "tag {} in {} of {} tracker frames at {:.2f} m: ({:.3f}, {:.3f}, {:.3f}), "
          "spread {:.1f} mm, {:.2f} px reprojection",
          id, loc.frames, frames.size(), loc.distance, loc.position.x, loc.position.y,
          loc.position.z, 1e3 * loc.spread, loc.reprojection);
      return loc.position;
    };
  }
  spec.bracket_ev = parse_evs(o.bracket);
  spec.bracket_size = static_cast<int>(spec.bracket_ev.size());
  if (!o.exposure.empty())
    spec.exposure_0ev = capture::parse_exposure_time(o.exposure, "--exposure");
  spec.gain = o.gain;
  if (!o.response.empty()) spec.response = capture::read_camera_response(o.response);
  spec.merge.align = o.align;
  const auto dims = parse_dims(o.res, 2, "--res");
  capture::UnwrapSpec& u = spec.unwrap;
  u.mapping = capture::parse_probe_mapping(o.mapping);
  u.view_dir = parse_point(o.view_dir, "--view-dir");
  u.up = parse_point(o.up, "--up");
  u.width = dims[0];
  u.height = dims[1];
  if (o.ball != "auto") {
    const Vec3 c = parse_point(o.ball, "--ball (cx,cy,r in pixels, or auto)");
    u.circle = capture::PixelCircle{c.x, c.y, c.z};
  }
  u.ball_distance = o.ball_distance;
  u.reflectance = o.reflectance;
  u.fisheye_fov_deg = o.fisheye_fov;
  if (!o.scene.empty()) {
    const Scene scene = load_scene_and_state(o.scene, std::nullopt);
    spec.manifest.scene = scene.name;
    spec.manifest.scene_hash = scene.source_hash;
    spec.manifest.capture_region = scene.capture_region;
    spec.manifest.light_state = to_json(current_light_state(scene));
  } else {
    spec.manifest.light_state = nlohmann::json::object();  // the session bounds the probes
  }
  const std::unique_ptr<capture::FrameSource> source = capture::open_frame_source(o.source);
  const auto manifest = capture::run_probe_session(
      *source, spec, o.out, [](const std::string& line) { spdlog::info("{}", line); });
  spdlog::info("{} probes -> {}/probes.json", manifest.probes.size(), o.out);
}

}  // namespace

void add_capture_command(CLI::App& app) {
  auto* capture = app.add_subcommand("capture", "Capture light probes");
  capture->require_subcommand(1);
  auto opts = std::make_shared<SynthOptions>();
  auto* synth = capture->add_subcommand("synth", "Path-trace equirectangular probes of a scene");
  synth->add_option("--scene", opts->scene, "Scene JSON")->required()->check(CLI::ExistingFile);
  synth->add_option("--state", opts->state, "Light-state JSON applied to the scene")
      ->check(CLI::ExistingFile);
  synth->add_option("--grid", opts->grid, "Probe grid NXxNYxNZ over the capture region")
      ->capture_default_str();
  synth->add_option("--at", opts->at, "A single probe at x,y,z instead of the grid");
  synth->add_option("--res", opts->res, "Probe resolution WxH (W = 2H)")->capture_default_str();
  synth->add_option("--spp", opts->spp, "Samples per pixel")
      ->capture_default_str()
      ->check(CLI::Range(1, 1 << 20));
  synth->add_option("--seed", opts->seed, "Random seed")->capture_default_str();
  synth->add_option("--out", opts->out, "Output folder (probes.json + probe_NNNN.exr)")->required();
  synth->add_option("--photos", opts->photos,
                    "mirror-ball|fisheye: a bracket of simulated photographs at --at instead "
                    "(photo_N.png, bracket.json, camera-response.json, shot.json)");
  synth->add_option("--view-dir", opts->view_dir, "--photos: camera -> ball (fisheye: its axis)")
      ->capture_default_str();
  synth->add_option("--up", opts->up, "--photos: the photograph's up")->capture_default_str();
  synth->add_option("--bracket", opts->bracket, "--photos: exposures in stops around 0 EV")
      ->capture_default_str();
  synth
      ->add_option("--exposure", opts->exposure,
                   "--photos: 0 EV exposure time (s, 1/60) or auto (median at 18 % grey)")
      ->capture_default_str();
  synth->add_option("--photo-size", opts->photo_size, "--photos: square frame size (pixels)")
      ->capture_default_str()
      ->check(CLI::Range(16, 4096));
  synth->add_option("--ball-radius", opts->ball_radius, "--photos: ball radius (m)")
      ->capture_default_str();
  synth->add_option("--distance", opts->distance, "--photos: camera to ball centre (m)")
      ->capture_default_str();
  synth->add_option("--reflectance", opts->reflectance, "--photos: the ball's reflectance")
      ->capture_default_str();
  synth->add_option("--fisheye-fov", opts->fisheye_fov, "--photos: fisheye field (degrees)")
      ->capture_default_str();
  synth->callback([opts] { run_synth(*opts); });

  auto so = std::make_shared<SessionOptions>();
  auto* probes = capture->add_subcommand(
      "probes",
      "A capture session: a bracket per probe from a frame source, merged, unwrapped, "
      "appended to probes.json");
  probes
      ->add_option("--source", so->source,
                   "Frame source: replay://DIR whose timestamp sidecar has exposure_s, or "
                   "v4l2:///dev/videoN or libcamera://ID with --exposure")
      ->required();
  probes->add_option("--at", so->at, "Probe positions x,y,z;x,y,z;... in capture order");
  probes->add_option("--pose", so->pose,
                     "tag:ID: each probe's position from the stand's AprilTag, seen by the "
                     "tracker camera (--tracking, --tracker), instead of --at");
  probes->add_option("--tracking", so->tracking, "--pose: tracking config (the tracker camera)")
      ->check(CLI::ExistingFile);
  probes->add_option("--tracker", so->tracker, "--pose: the tracker camera's frame source");
  probes
      ->add_option("--tracker-frames", so->tracker_frames,
                   "--pose: tracker frames averaged per probe")
      ->capture_default_str()
      ->check(CLI::Range(1, 1000));
  probes
      ->add_option("--tag-size", so->tag_size,
                   "--pose: the tag's black square (m); default the tracking config's")
      ->check(CLI::NonNegativeNumber);
  probes
      ->add_option("--tag-offset", so->tag_offset,
                   "--pose: the ball's centre in the tag's frame (m; x right, y down, z into "
                   "the tag)")
      ->capture_default_str();
  probes->add_option("--probes", so->probe_count, "--pose: how many probes")
      ->capture_default_str()
      ->check(CLI::Range(1, 100000));
  probes->add_option("--bracket", so->bracket, "The bracket's exposures in stops (its size counts)")
      ->capture_default_str();
  probes->add_option("--exposure", so->exposure,
                     "0 EV exposure time (s, 1/60): each frame's is set through the camera's "
                     "controls (v4l2://: manual exposure, exposure absolute; libcamera://: "
                     "AeEnable off, ExposureTime)");
  probes->add_option(
      "--gain", so->gain,
      "With --exposure: the camera's gain (V4L2: its gain control's units; libcamera: "
      "AnalogueGain, e.g. 2)");
  probes->add_option("--response", so->response, "Camera response JSON (tilf probe response)")
      ->check(CLI::ExistingFile);
  probes->add_flag("--align", so->align, "Align each bracket (AlignMTB)");
  probes->add_option("--mapping", so->mapping, "mirror-ball|fisheye")->capture_default_str();
  probes->add_option("--view-dir", so->view_dir, "Camera -> ball, room coordinates")->required();
  probes->add_option("--up", so->up, "The photographs' up")->capture_default_str();
  probes->add_option("--ball", so->ball, "Ball circle cx,cy,r px, or auto")->capture_default_str();
  probes
      ->add_option("--ball-distance", so->ball_distance,
                   "Camera to ball in ball radii (0: orthographic)")
      ->capture_default_str();
  probes->add_option("--ball-reflectance", so->reflectance, "The ball's reflectance")
      ->capture_default_str();
  probes->add_option("--fisheye-fov", so->fisheye_fov, "Fisheye field (degrees)")
      ->capture_default_str();
  probes->add_option("--res", so->res, "Probe resolution WxH (W = 2H)")->capture_default_str();
  probes->add_option("--scene", so->scene, "The room's scene (name, hash, capture region)")
      ->check(CLI::ExistingFile);
  probes->add_option("--out", so->out, "Output folder (probes.json, probe_NNNN.exr + masks)")
      ->required();
  probes->callback([so] { run_session(*so); });
}

}  // namespace tilf::cli
