#include <tilf/capture/frame_timestamps.hpp>
#include <tilf/capture/synthetic_footage.hpp>
#include <tilf/render/json_reader.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/render_scene.hpp>
#include <tilf/render/renderer.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

#include <nlohmann/json.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/videoio.hpp>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>

#include <tilf/capture/sidecar_json.hpp>

namespace tilf::capture {
namespace {

using nlohmann::json;

using json_reader::JsonObject;

constexpr const char* kTruthFormat = "tilf-footage-truth";
constexpr int kTruthVersion = 1;

// Rotates v by the shortest rotation taking unit a to unit b; for b = -a, by a half turn about
// an axis perpendicular to a.
Vec3 rotate_between(const Vec3& a, const Vec3& b, const Vec3& v) {
  const Vec3 axis = glm::cross(a, b);
  const float s = glm::length(axis);
  const float c = glm::dot(a, b);
  if (s < 1e-6f) {
    if (c > 0.0f) return v;
    const Vec3 helper = std::abs(a.x) < 0.9f ? Vec3(1.0f, 0.0f, 0.0f) : Vec3(0.0f, 1.0f, 0.0f);
    const Vec3 k = glm::normalize(glm::cross(a, helper));
    return 2.0f * k * glm::dot(k, v) - v;
  }
  const Vec3 k = axis / s;
  return v * c + glm::cross(k, v) * s + k * glm::dot(k, v) * (1.0f - c);
}

Vec3 rotate_about(const Vec3& axis, float angle, const Vec3& v) {
  const float c = std::cos(angle), s = std::sin(angle);
  return v * c + glm::cross(axis, v) * s + axis * glm::dot(axis, v) * (1.0f - c);
}

LightChange change_of(const Light& l) {
  return LightChange{l.id, l.position, l.direction, std::nullopt, l.intensity, l.color, l.on};
}

}  // namespace

int Trajectory::frame_count() const {
  // Frames at 0, 1/fps, ... strictly before duration (a 1 s clip at 30 fps has 30 frames).
  return std::max(1, static_cast<int>(std::ceil(duration * fps - 1e-9)));
}

Trajectory parse_trajectory(const json& j, const Scene& scene) {
  using json_reader::fail;
  const JsonObject root(j, "");
  root.allow({"fps", "duration", "start", "events", "description"}, "a trajectory");
  Trajectory tr;
  tr.fps = root.number_double_or("fps", 30.0, json_reader::kPositive);
  tr.duration = root.number_double("duration", json_reader::kPositive);
  if (root.has("start")) {
    try {
      tr.start = parse_light_state(j.at("start"), scene);
    } catch (const SceneError& e) {
      throw SceneError(e.field().empty() ? "start" : "start." + e.field(), e.message());
    }
  }
  if (root.has("events")) {
    const json& events = root.array("events");
    for (std::size_t i = 0; i < events.size(); ++i) {
      const std::string f = json_reader::field_index("events", i);
      const JsonObject e(events[i], f);
      TrajectoryEvent ev;
      ev.t = e.number_double("t", json_reader::kNonNegative);
      ev.duration = e.number_double_or("duration", 0.0, json_reader::kNonNegative);
      if (ev.t + ev.duration > tr.duration)
        fail(e.field("t"), "the event ends after the clip's duration");
      if (!e.has("light") || !e.at("light").is_string())
        fail(e.field("light"), "must name a light");
      json change = json::object();
      for (const auto& [key, v] : e.value().items()) {
        if (key == "t" || key == "duration") continue;
        change[key == "light" ? "id" : key] = v;
      }
      if (change.size() < 2)
        fail(f, "changes nothing (give position, direction, intensity, color or on)");
      try {
        ev.target = parse_light_state(json{{"lights", json::array({change})}}, scene).lights.at(0);
      } catch (const SceneError& err) {
        // "lights[0].id" → "events[i].light": the path in the trajectory file.
        std::string field = err.field();
        const std::string prefix = "lights[0]";
        if (field.rfind(prefix, 0) == 0) field = f + field.substr(prefix.size());
        if (field == f + ".id") field = f + ".light";
        throw SceneError(field, err.message());
      }
      tr.events.push_back(std::move(ev));
    }
  }
  std::stable_sort(tr.events.begin(), tr.events.end(),
                   [](const TrajectoryEvent& a, const TrajectoryEvent& b) { return a.t < b.t; });
  // One light's events must not overlap: each ramps from where the previous one ended.
  for (std::size_t a = 0; a < tr.events.size(); ++a) {
    for (std::size_t b = a + 1; b < tr.events.size(); ++b) {
      const auto& ea = tr.events[a];
      const auto& eb = tr.events[b];
      if (ea.target.id == eb.target.id && eb.t < ea.t + ea.duration) {
        fail("events", "events of light '" + ea.target.id + "' at t=" + std::to_string(ea.t) +
                           " and t=" + std::to_string(eb.t) + " overlap");
      }
    }
  }
  return tr;
}

Trajectory load_trajectory(const std::filesystem::path& path, const Scene& scene) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read trajectory " + path.string());
  std::stringstream text;
  text << in.rdbuf();
  try {
    return parse_trajectory(parse_json(text.str()), scene);
  } catch (const SceneError& e) {
    throw SceneError(path.string(), e.field(), e.message());
  }
}

std::vector<Light> lights_at(const Scene& base, const Trajectory& tr, double t) {
  Scene scene;
  scene.lights = base.lights;
  apply_light_state(scene, tr.start);
  for (const auto& ev : tr.events) {
    if (t < ev.t) break;  // sorted by start time
    Light& l = *scene.find_light(ev.target.id);
    const float f = ev.duration > 0.0
                        ? static_cast<float>(std::clamp((t - ev.t) / ev.duration, 0.0, 1.0))
                        : 1.0f;
    LightChange c;
    c.id = l.id;
    const auto& g = ev.target;
    if (g.position) c.position = glm::mix(l.position, *g.position, f);
    if (g.direction) c.direction = glm::normalize(glm::mix(l.direction, *g.direction, f));
    if (g.intensity) c.intensity = glm::mix(l.intensity, *g.intensity, f);
    if (g.color) c.color = glm::mix(l.color, *g.color, f);
    if (g.on) c.on = *g.on;  // a switch is instantaneous
    apply_light_state(scene, LightState{{c}});
  }
  return scene.lights;
}

// ---------------------------------------------------------------------------------------------

namespace {

// A flat object drawn over the background: centre, unit axes spanning its plane, and a
// radiance lookup in plane coordinates (metres); nullopt outside the object.
struct Plane {
  Vec3 centre{0.0f};
  Vec3 ex{1.0f, 0.0f, 0.0f}, ey{0.0f, 1.0f, 0.0f};
  float extent = 0.0f;  // bounding radius, for the pixel box
  enum class Kind { Marker, Disc } kind = Kind::Disc;
  float radius = 0.0f;  // disc
  const MarkerMount* mount = nullptr;
  float radiance = 0.0f;  // disc
};

}  // namespace

struct FootageRenderer::Impl {
  Scene scene;
  Camera camera;
  std::vector<MarkerMount> markers;
  Trajectory trajectory;
  FootageSettings s;
  EmbreeDevice device;
  // Marker orientation at the start (columns: marker x, y, z in the scene frame) and the
  // light direction it was computed for.
  std::vector<Mat3> start_rotation;
  std::vector<Vec3> start_direction;
  // Background cache: re-rendered only when the light states change.
  std::optional<std::vector<Light>> background_lights;
  Image background;

  Impl(Scene sc, const Camera& cam, std::vector<MarkerMount> mk, Trajectory tr,
       const FootageSettings& settings)
      : scene(std::move(sc)),
        camera(cam),
        markers(std::move(mk)),
        trajectory(std::move(tr)),
        s(settings) {
    if (s.width <= 0 || s.height <= 0) throw std::invalid_argument("footage: bad resolution");
    if (camera.type != CameraType::Perspective)
      throw std::invalid_argument("footage: the tracker camera must be a perspective camera");
    const auto lights0 = lights_at(scene, trajectory, 0.0);
    for (const auto& m : markers) {
      const auto it = std::find_if(lights0.begin(), lights0.end(),
                                   [&](const Light& l) { return l.id == m.light; });
      if (it == lights0.end())
        throw std::invalid_argument("footage: marker on unknown light '" + m.light + "'");
      if (m.side < 3 || m.cells.size() != static_cast<std::size_t>(m.side) * m.side)
        throw std::invalid_argument("footage: marker on '" + m.light + "' has no cell pattern");
      start_rotation.push_back(facing_rotation(m, *it));
      start_direction.push_back(it->direction);
    }
  }

  // R with R · light_direction(marker) = the light's direction, turned about that direction
  // so that the marker's face (-z) looks at the camera as squarely as possible.
  Mat3 facing_rotation(const MarkerMount& m, const Light& light) const {
    const Vec3 d = light.direction;
    const Vec3 dm = glm::normalize(m.light_direction);
    Mat3 best(1.0f);
    float best_dot = -2.0f;
    for (int step = 0; step < 720; ++step) {
      const float angle = glm::radians(0.5f * static_cast<float>(step));
      Mat3 r;
      for (int c = 0; c < 3; ++c) {
        Vec3 axis(0.0f);
        axis[c] = 1.0f;
        r[c] = rotate_about(d, angle, rotate_between(dm, d, axis));
      }
      const Vec3 centre = light.position - r * m.light_offset;
      const float facing = glm::dot(-r[2], glm::normalize(camera.position - centre));
      if (facing > best_dot) {
        best_dot = facing;
        best = r;
      }
    }
    return best;
  }

  void add_planes(const std::vector<Light>& lights, std::vector<Plane>& out) const {
    for (std::size_t i = 0; i < markers.size(); ++i) {
      const MarkerMount& m = markers[i];
      const Light& l = *std::find_if(lights.begin(), lights.end(),
                                     [&](const Light& x) { return x.id == m.light; });
      Mat3 r;
      for (int c = 0; c < 3; ++c)
        r[c] =
            glm::normalize(rotate_between(start_direction[i], l.direction, start_rotation[i][c]));
      const Vec3 centre = l.position - r * m.light_offset;
      const float emission = l.on ? l.intensity * luminance(l.color) : 0.0f;
      Plane lamp;  // a billboard facing the camera
      lamp.centre = l.position;
      const Vec3 back = camera.orientation[2];
      lamp.ex = camera.orientation[0];
      lamp.ey = glm::cross(back, lamp.ex);
      lamp.radius = lamp.extent = s.lamp_radius;
      lamp.radiance = static_cast<float>(s.lamp_radiance) * emission;
      if (s.lamp_radiance > 0.0 && s.lamp_radius > 0.0f) out.push_back(lamp);
      Plane marker;
      marker.kind = Plane::Kind::Marker;
      marker.centre = centre;
      marker.ex = r[0];
      marker.ey = r[1];
      marker.mount = &m;
      const float cell = m.size / static_cast<float>(m.side - 2);
      marker.extent = 0.75f * cell * m.side;  // > half the diagonal
      out.push_back(marker);
      if (m.patch_radius > 0.0f) {
        Plane patch;
        patch.centre = centre + r * m.patch_offset;
        patch.ex = r[0];
        patch.ey = r[1];
        patch.radius = patch.extent = m.patch_radius;
        patch.radiance = static_cast<float>(s.patch_radiance) * emission;
        out.push_back(patch);
      }
    }
  }

  std::optional<float> radiance_at(const Plane& p, const Vec3& hit) const {
    const Vec3 d = hit - p.centre;
    const float u = glm::dot(d, p.ex), v = glm::dot(d, p.ey);
    if (p.kind == Plane::Kind::Disc) {
      if (u * u + v * v > p.radius * p.radius) return std::nullopt;
      return p.radiance;
    }
    const MarkerMount& m = *p.mount;
    const float cell = m.size / static_cast<float>(m.side - 2);
    const float half = 0.5f * cell * static_cast<float>(m.side);
    if (!(std::abs(u) < half && std::abs(v) < half)) return std::nullopt;
    const int col = static_cast<int>(std::floor((u + half) / cell));
    const int row = static_cast<int>(std::floor((v + half) / cell));
    if (col < 0 || row < 0 || col >= m.side || row >= m.side) return std::nullopt;
    return m.cells[static_cast<std::size_t>(row) * m.side + col] > 127
               ? static_cast<float>(s.marker_white)
               : static_cast<float>(s.marker_black);
  }

  // Draws the planes over hdr (scene radiance, luminance), supersampled within each plane's
  // projected box.
  void draw(const std::vector<Plane>& planes, std::vector<float>& hdr) const {
    const float aspect = static_cast<float>(s.width) / static_cast<float>(s.height);
    const float h = std::tan(0.5f * camera.fov_y);
    const Mat3 inv = glm::transpose(camera.orientation);
    const int n = std::max(1, s.supersample);
    // Painter's order, far to near, so a nearer marker hides a farther one.
    std::vector<const Plane*> order;
    for (const Plane& p : planes)
      order.push_back(&p);
    std::stable_sort(order.begin(), order.end(), [&](const Plane* a, const Plane* b) {
      return glm::length(a->centre - camera.position) > glm::length(b->centre - camera.position);
    });
    for (const Plane* pp : order) {
      const Plane& p = *pp;
      // Pixel box of the bounding sphere's projection (generous, clipped to the image).
      const Vec3 c = inv * (p.centre - camera.position);
      // Objects within two extents of the camera plane are skipped: their box would be
      // unbounded, and no marker is ever that close to a tracker.
      if (-c.z < 2.0f * p.extent) continue;
      const float depth = -c.z;
      const float px = (c.x / (depth * aspect * h) + 1.0f) * 0.5f * s.width;
      const float py = (1.0f - c.y / (depth * h)) * 0.5f * s.height;
      const float r = p.extent / (depth - p.extent) * 0.5f * s.height / h + 2.0f;
      // Clamped as floats first: a box far off-screen must not overflow the int conversion.
      const auto clamp_px = [](float v, int hi) {
        return static_cast<int>(std::clamp(v, 0.0f, static_cast<float>(hi)));
      };
      const int x0 = clamp_px(px - r, s.width - 1), x1 = clamp_px(px + r, s.width - 1);
      const int y0 = clamp_px(py - r, s.height - 1), y1 = clamp_px(py + r, s.height - 1);
      if (px + r < 0.0f || py + r < 0.0f || px - r > s.width || py - r > s.height) continue;
      const Vec3 normal = glm::cross(p.ex, p.ey);
      for (int y = y0; y <= y1; ++y) {
        for (int x = x0; x <= x1; ++x) {
          float& pixel = hdr[static_cast<std::size_t>(y) * s.width + x];
          float sum = 0.0f;
          int covered = 0;
          for (int sy = 0; sy < n; ++sy) {
            for (int sx = 0; sx < n; ++sx) {
              const Vec2 film((x + (sx + 0.5f) / n) / s.width, (y + (sy + 0.5f) / n) / s.height);
              const Ray ray = camera.generate(film, aspect);
              const float denom = glm::dot(ray.dir, normal);
              if (std::abs(denom) < 1e-9f) continue;
              const float t = glm::dot(p.centre - ray.origin, normal) / denom;
              if (t <= 0.0f) continue;
              const auto value = radiance_at(p, ray.origin + t * ray.dir);
              if (!value) continue;
              sum += *value;
              ++covered;
            }
          }
          if (covered > 0) {
            const float w = static_cast<float>(covered) / static_cast<float>(n * n);
            pixel = (1.0f - w) * pixel + sum / static_cast<float>(n * n);
          }
        }
      }
    }
  }

  const Image& background_for(const std::vector<Light>& lights, int index) {
    const auto same = [](const std::vector<Light>& a, const std::vector<Light>& b) {
      for (std::size_t i = 0; i < a.size(); ++i) {
        if (a[i].position != b[i].position || a[i].direction != b[i].direction ||
            a[i].intensity != b[i].intensity || a[i].color != b[i].color || a[i].on != b[i].on)
          return false;
      }
      return true;
    };
    if (!background_lights || (!s.static_background && !same(*background_lights, lights))) {
      Scene sc = scene;
      sc.lights = lights;
      const RenderScene rs(device, std::move(sc));
      const BlackIncidentLight black;
      PathTracerOptions opts;
      opts.max_depth = s.max_depth;
      const PathTracer tracer(rs, black, opts);
      RenderSettings rs_settings;
      rs_settings.width = s.width;
      rs_settings.height = s.height;
      rs_settings.seed = Rng::mix(s.seed) ^ Rng::mix(static_cast<std::uint64_t>(index) + 1);
      background = render_image(tracer, camera, rs_settings, s.spp);
      background_lights = lights;
    }
    return background;
  }

  std::vector<std::uint8_t> render(int index) {
    const double t = trajectory.frame_time(index);
    const Image& bg = background_for(lights_at(scene, trajectory, t), index);
    const std::size_t npix = static_cast<std::size_t>(s.width) * s.height;
    std::vector<float> base(npix);
    for (std::size_t i = 0; i < npix; ++i)
      base[i] = luminance(bg.pixels[i]);
    // Motion blur: the drawn objects at sub-frame times across the shutter, averaged. The
    // room behind them changes slowly and keeps its frame-time rendering.
    const int nb = std::max(1, s.blur_samples);
    std::vector<float> hdr(npix, 0.0f);
    for (int b = 0; b < nb; ++b) {
      const double tb = nb == 1 ? t : t + ((b + 0.5) / nb - 0.5) * s.shutter / trajectory.fps;
      std::vector<Plane> planes;
      add_planes(lights_at(scene, trajectory, std::max(0.0, tb)), planes);
      std::vector<float> sub = base;
      draw(planes, sub);
      for (std::size_t i = 0; i < npix; ++i)
        hdr[i] += sub[i] / static_cast<float>(nb);
    }
    // Exposure, then bloom: the energy above full scale spills into a Gaussian halo (lens
    // glare and sensor blooming), added before the clip, so lamps grow bright discs.
    for (auto& v : hdr)
      v *= static_cast<float>(s.exposure);
    if (s.bloom > 0.0) {
      cv::Mat excess(s.height, s.width, CV_32F);
      for (std::size_t i = 0; i < npix; ++i)
        excess.at<float>(static_cast<int>(i)) = std::max(0.0f, hdr[i] - 1.0f);
      cv::Mat halo;
      cv::GaussianBlur(excess, halo, cv::Size(0, 0), s.bloom_radius);
      for (std::size_t i = 0; i < npix; ++i)
        hdr[i] += static_cast<float>(s.bloom) * halo.at<float>(static_cast<int>(i));
    }
    std::mt19937_64 rng(Rng::mix(s.seed * 0x9E37u + static_cast<std::uint64_t>(index)));
    std::normal_distribution<float> noise(0.0f, static_cast<float>(s.noise));
    std::vector<std::uint8_t> out(npix);
    const float inv_gamma = static_cast<float>(1.0 / s.gamma);
    for (std::size_t i = 0; i < npix; ++i) {
      const float x = std::clamp(hdr[i], 0.0f, 1.0f);
      float v = 255.0f * (inv_gamma == 1.0f ? x : std::pow(x, inv_gamma));
      if (s.noise > 0.0) v += noise(rng);
      out[i] = static_cast<std::uint8_t>(std::clamp(std::lround(v), 0L, 255L));
    }
    return out;
  }
};

FootageRenderer::FootageRenderer(Scene scene, const Camera& camera,
                                 std::vector<MarkerMount> markers, Trajectory trajectory,
                                 const FootageSettings& settings)
    : impl_(std::make_unique<Impl>(std::move(scene), camera, std::move(markers),
                                   std::move(trajectory), settings)) {}

FootageRenderer::~FootageRenderer() = default;

int FootageRenderer::frame_count() const {
  return impl_->trajectory.frame_count();
}

int FootageRenderer::width() const {
  return impl_->s.width;
}

int FootageRenderer::height() const {
  return impl_->s.height;
}

std::int64_t FootageRenderer::timestamp_ns(int index) const {
  return std::llround(impl_->trajectory.frame_time(index) * 1e9);
}

std::vector<std::uint8_t> FootageRenderer::render_frame(int index) {
  return impl_->render(index);
}

LightState FootageRenderer::truth(int index) const {
  LightState st;
  for (const Light& l :
       lights_at(impl_->scene, impl_->trajectory, impl_->trajectory.frame_time(index)))
    st.lights.push_back(change_of(l));
  return st;
}

FootageFiles footage_files(const std::filesystem::path& video) {
  FootageFiles f;
  f.video = video;
  f.timestamps = std::filesystem::path(video).replace_extension(".json");
  f.truth = std::filesystem::path(video).replace_extension(".truth.json");
  return f;
}

int write_footage(FootageRenderer& renderer, const FootageFiles& files, double fps,
                  const std::string& codec, Progress* progress) {
  int fourcc = 0;
  if (codec == "ffv1") {
    fourcc = cv::VideoWriter::fourcc('F', 'F', 'V', '1');
  } else if (codec == "h264") {
    fourcc = cv::VideoWriter::fourcc('H', '2', '6', '4');
  } else {
    throw std::invalid_argument("footage codec must be ffv1 or h264 (got '" + codec + "')");
  }
  const cv::Size size(renderer.width(), renderer.height());
  cv::VideoWriter writer(files.video.string(), cv::CAP_FFMPEG, fourcc, fps, size, true);
  if (!writer.isOpened())
    throw std::runtime_error("cannot open " + files.video.string() + " for writing (" + codec +
                             ")");
  FrameTimestamps ts;
  json frames = json::array();
  const int n = renderer.frame_count();
  if (progress != nullptr) progress->expect(static_cast<std::uint64_t>(n));
  for (int i = 0; i < n; ++i) {
    std::vector<std::uint8_t> gray = renderer.render_frame(i);
    if (progress != nullptr) progress->advance();
    const cv::Mat g(size, CV_8UC1, gray.data());
    cv::Mat bgr;
    cv::cvtColor(g, bgr, cv::COLOR_GRAY2BGR);
    writer.write(bgr);
    ts.t_ns.push_back(renderer.timestamp_ns(i));
    frames.push_back(
        {{"t_ns", ts.t_ns.back()}, {"lights", to_json(renderer.truth(i)).at("lights")}});
  }
  writer.release();
  write_frame_timestamps(files.timestamps, ts);
  const json truth = {
      {"format", kTruthFormat}, {"version", kTruthVersion}, {"fps", fps}, {"frames", frames}};
  std::ofstream out(files.truth);
  out << truth.dump() << "\n";
  if (!out) throw std::runtime_error("cannot write " + files.truth.string());
  return n;
}

FootageTruth read_footage_truth(const std::filesystem::path& path) {
  const json j = detail::read_sidecar_json(path, "footage truth");
  return detail::naming_file(path, [&] {
    const JsonObject root(j, "");
    detail::check_sidecar_format(root, kTruthFormat, kTruthVersion);
    FootageTruth t;
    const json& frames = root.array("frames");
    for (std::size_t i = 0; i < frames.size(); ++i) {
      const JsonObject f(frames[i], json_reader::field_index("frames", i));
      t.t_ns.push_back(f.integer<std::int64_t>("t_ns"));
      LightState st;
      const json& lights = f.array("lights");
      for (std::size_t k = 0; k < lights.size(); ++k) {
        const JsonObject l(lights[k], json_reader::field_index(f.field("lights"), k));
        LightChange c;
        c.id = l.string("id");
        c.position = l.vec3("position");
        c.direction = l.vec3("direction");
        c.intensity = l.number("intensity");
        c.color = l.vec3("color");
        c.on = l.boolean("on");
        st.lights.push_back(c);
      }
      t.frames.push_back(std::move(st));
    }
    return t;
  });
}

}  // namespace tilf::capture
