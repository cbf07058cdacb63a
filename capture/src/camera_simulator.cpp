#include <tilf/capture/camera_simulator.hpp>
#include <tilf/capture/probe_mapping.hpp>
#include <tilf/render/camera.hpp>
#include <tilf/render/renderer.hpp>

#include <tbb/parallel_for.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <cmath>
#include <random>
#include <stdexcept>

#include <tilf/capture/atomic_file.hpp>

namespace tilf::capture {
namespace {

void check_size(int size, int spp, const char* what) {
  if (size <= 0 || spp <= 0)
    throw std::invalid_argument(std::string(what) + ": size and spp must be > 0");
}

// The room seen by a camera, with a perfect-mirror sphere in front of it. The sphere is not
// part of the ray-traced scene (it would shadow and light the room a little, as a real ball
// does; the probe it stands for is measured without it).
class MirrorBallView final : public RadianceEstimator {
 public:
  MirrorBallView(const PathTracer& tracer, const MirrorBallShot& shot)
      : tracer_(tracer), shot_(shot) {}

  Rgb radiance(const Ray& ray, Rng& rng, RayCounts* counts) const override {
    const Vec3 oc = ray.origin - shot_.centre;
    const float b = glm::dot(oc, ray.dir);
    const float c = glm::dot(oc, oc) - shot_.radius * shot_.radius;
    const float disc = b * b - c;
    if (disc < 0.0f) return tracer_.radiance(ray, rng, counts);
    const float t = -b - std::sqrt(disc);
    if (t <= 0.0f) return tracer_.radiance(ray, rng, counts);
    const Vec3 p = ray.origin + t * ray.dir;
    const Vec3 n = glm::normalize(p - shot_.centre);
    Ray reflected;
    reflected.dir = glm::normalize(ray.dir - 2.0f * glm::dot(ray.dir, n) * n);
    reflected.origin = p + n * tracer_.scene().epsilon();
    return shot_.reflectance * tracer_.radiance(reflected, rng, counts);
  }

 private:
  const PathTracer& tracer_;
  const MirrorBallShot& shot_;
};

// The perspective camera's field: the ball's angular radius asin(R / d) takes `fill` of the
// frame's half-width on the image plane.
float shot_fov(const MirrorBallShot& s) {
  const float alpha = std::asin(s.radius / s.distance);
  return 2.0f * std::atan(std::tan(alpha) / s.fill);
}

std::uint8_t quantise(double pixel) {
  return static_cast<std::uint8_t>(std::clamp(std::lround(255.0 * pixel), 0L, 255L));
}

}  // namespace

PixelCircle ball_circle(const MirrorBallShot& s) {
  const float half = 0.5f * static_cast<float>(s.size);
  return {half, half, s.fill * half};
}

Image render_mirror_ball(const PathTracer& tracer, const MirrorBallShot& shot) {
  check_size(shot.size, shot.spp, "mirror-ball shot");
  if (!(shot.radius > 0.0f) || !(shot.distance > shot.radius) || !(shot.fill > 0.0f) ||
      !(shot.fill <= 1.0f))
    throw std::invalid_argument("mirror-ball shot: need 0 < radius < distance and 0 < fill <= 1");
  const ViewFrame frame = ViewFrame::from(shot.view_dir, shot.up, "mirror-ball shot");
  const Vec3 eye = shot.centre - shot.distance * frame.forward;
  const Camera camera = Camera::look_at(eye, shot.centre, frame.up, shot_fov(shot));
  const MirrorBallView view(tracer, shot);
  RenderSettings rs;
  rs.width = rs.height = shot.size;
  rs.seed = shot.seed;
  return render_image(view, camera, rs, shot.spp);
}

Image render_fisheye(const PathTracer& tracer, const FisheyeShot& shot) {
  check_size(shot.size, shot.spp, "fisheye shot");
  const ViewFrame frame = ViewFrame::from(shot.view_dir, shot.up, "fisheye shot");
  const float fov = glm::radians(shot.fov_deg);
  const int n = shot.size;
  const float half = 0.5f * static_cast<float>(n);
  Image img(n, n);
  tbb::parallel_for(0, n, [&](int y) {
    for (int x = 0; x < n; ++x) {
      const std::size_t pixel = static_cast<std::size_t>(y) * n + x;
      Rgb sum(0.0f);
      for (int s = 0; s < shot.spp; ++s) {
        Rng rng(Rng::mix(shot.seed) ^ Rng::mix(pixel), static_cast<std::uint64_t>(s));
        const Vec2 j = rng.uniform2();
        const Vec2 q((x + j.x - half) / half, (y + j.y - half) / half);
        if (glm::dot(q, q) > 1.0f) continue;  // outside the image circle: the lens gives black
        Ray ray;
        ray.origin = shot.position;
        ray.dir = fisheye_direction(frame, q, fov);
        sum += tracer.radiance(ray, rng);
      }
      img.pixels[pixel] = sum / static_cast<float>(shot.spp);
    }
  });
  return img;
}

double sensor_response(const SensorModel& m, double sensor) {
  const double y = std::pow(std::clamp(sensor / m.full_well, 0.0, 1.0), 1.0 / m.gamma);
  if (m.s_curve <= 0.0) return y;
  return 0.5 + 0.5 * std::tanh(m.s_curve * (y - 0.5)) / std::tanh(0.5 * m.s_curve);
}

double inverse_sensor_response(const SensorModel& m, double pixel) {
  const double p = std::clamp(pixel, 0.0, 1.0);
  const double y = m.s_curve <= 0.0
                       ? p
                       : 0.5 + std::atanh((2.0 * p - 1.0) * std::tanh(0.5 * m.s_curve)) / m.s_curve;
  return m.full_well * std::pow(std::clamp(y, 0.0, 1.0), m.gamma);
}

CameraResponse simulated_response(const SensorModel& m) {
  CameraResponse r;
  r.method = "simulated";
  for (int z = 0; z < 256; ++z)
    r.inverse.push_back(Rgb(static_cast<float>(inverse_sensor_response(m, z / 255.0) / m.gain)));
  return r;
}

double metered_exposure(const Image& radiance, const SensorModel& m) {
  std::vector<float> lum;
  for (const Rgb& c : radiance.pixels)
    lum.push_back(luminance(c));
  if (lum.empty()) throw std::invalid_argument("metered_exposure: empty image");
  std::nth_element(lum.begin(), lum.begin() + static_cast<std::ptrdiff_t>(lum.size() / 2),
                   lum.end());
  const double median = std::max(1e-9, static_cast<double>(lum[lum.size() / 2]));
  return 0.18 * m.full_well / (m.gain * median);
}

Frame expose(const Image& radiance, double exposure_time, const SensorModel& m,
             std::uint64_t seed) {
  if (!(exposure_time > 0.0)) throw std::invalid_argument("expose: exposure time must be > 0");
  Frame f;
  f.width = radiance.width;
  f.height = radiance.height;
  f.format = PixelFormat::Bgr8;
  f.pixels.resize(radiance.size() * 3);
  std::mt19937_64 rng(Rng::mix(seed));
  std::normal_distribution<double> normal(0.0, 1.0);
  const double cx = 0.5 * radiance.width, cy = 0.5 * radiance.height;
  const double corner2 = cx * cx + cy * cy;
  for (int y = 0; y < radiance.height; ++y) {
    for (int x = 0; x < radiance.width; ++x) {
      const double dx = x + 0.5 - cx, dy = y + 0.5 - cy;
      const double falloff = 1.0 - m.vignetting * (dx * dx + dy * dy) / corner2;
      const Rgb& l = radiance.at(x, y);
      const std::size_t o = (static_cast<std::size_t>(y) * radiance.width + x) * 3;
      for (int c = 0; c < 3; ++c) {
        const double signal = std::max(0.0, m.gain * exposure_time * falloff * l[c]);
        const double sigma = std::sqrt(m.shot_noise * signal + m.read_noise * m.read_noise);
        const double sensed = std::clamp(signal + sigma * normal(rng), 0.0, m.full_well);
        f.pixels[o + 2 - c] = quantise(sensor_response(m, sensed));  // BGR
      }
    }
  }
  return f;
}

std::vector<double> bracket_times(double t0, const std::vector<double>& evs) {
  std::vector<double> out;
  for (const double ev : evs)
    out.push_back(t0 * std::exp2(ev));
  return out;
}

Bracket write_simulated_bracket(const Image& radiance, const std::vector<double>& times,
                                const SensorModel& model, std::uint64_t seed,
                                const std::filesystem::path& out_dir, const std::string& stem) {
  std::filesystem::create_directories(out_dir);
  Bracket b;
  for (std::size_t i = 0; i < times.size(); ++i) {
    const Frame f = expose(radiance, times[i], model, Rng::mix(seed) ^ Rng::mix(i + 1));
    const cv::Mat mat(f.height, f.width, CV_8UC3, const_cast<std::uint8_t*>(f.pixels.data()));
    const std::filesystem::path file = out_dir / (stem + "_" + std::to_string(i) + ".png");
    write_atomically(file, [&](const std::filesystem::path& tmp) {
      if (!cv::imwrite(tmp.string(), mat))
        throw std::runtime_error(file.string() + ": cannot write the PNG");
    });
    b.frames.push_back({file, times[i]});
  }
  write_bracket_sidecar(out_dir / "bracket.json", b);
  return b;
}

}  // namespace tilf::capture
