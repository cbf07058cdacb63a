#pragma once
// A camera simulator for tests: what a real camera records of a mirror ball (or through an
// equidistant fisheye) at a probe position in a room, rendered by the path tracer, then
// exposed through a sensor and a tone curve: vignetting, photon and read noise, clipping at
// full well, a nonlinear response (gamma with an S-curve), 8-bit quantisation.
#include <tilf/capture/camera_response.hpp>
#include <tilf/capture/exposure_bracket.hpp>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/probe_mapping.hpp>
#include <tilf/render/image.hpp>
#include <tilf/render/path_tracer.hpp>

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace tilf::capture {

// A mirror ball photographed from `distance` along -view_dir by a perspective camera whose
// square frame the ball's silhouette fills to `fill` of its width.
struct MirrorBallShot {
  Vec3 centre{0.0f};
  float radius = 0.05f;              // m
  Vec3 view_dir{0.0f, 0.0f, -1.0f};  // camera -> ball, room frame
  Vec3 up{0.0f, 1.0f, 0.0f};
  float distance = 1.5f;  // m, camera to ball centre
  float fill = 0.9f;
  float reflectance = 1.0f;  // of the ball's coating, uniform
  int size = 192;
  int spp = 32;
  std::uint64_t seed = 1;
};

// An equidistant fisheye at `position` looking along view_dir; the image circle is inscribed in
// the square frame, outside it the frame is black.
struct FisheyeShot {
  Vec3 position{0.0f};
  Vec3 view_dir{0.0f, 0.0f, -1.0f};
  Vec3 up{0.0f, 1.0f, 0.0f};
  float fov_deg = 190.0f;
  int size = 192;
  int spp = 32;
  std::uint64_t seed = 1;
};

// The ball's circle in the frame of a MirrorBallShot.
PixelCircle ball_circle(const MirrorBallShot& shot);

// Radiance reaching each pixel of the sensor (linear, the room's units).
Image render_mirror_ball(const PathTracer& tracer, const MirrorBallShot& shot);
Image render_fisheye(const PathTracer& tracer, const FisheyeShot& shot);

struct SensorModel {
  double gain = 1.0;         // sensor units per radiance unit and second of exposure
  double full_well = 1.0;    // sensor units at which a pixel clips
  double shot_noise = 1e-3;  // photon noise: variance per sensor unit of signal
  double read_noise = 2e-3;  // standard deviation, sensor units
  double vignetting = 0.08;  // relative loss at the frame's corners (1 - v r^2, r = 1 there)
  double gamma = 2.2;        // tone curve: s-curve(x^(1/gamma))
  double s_curve = 1.5;      // contrast of the tanh S-curve; 0 gives a pure gamma
};

// The tone curve: sensor value in [0, full_well] -> pixel value in [0, 1], and its inverse.
double sensor_response(const SensorModel& m, double sensor);
double inverse_sensor_response(const SensorModel& m, double pixel);

// The simulated camera's own curve as a response file would hold it: inverse[z] is the
// radiance x time that reaches level z (vignetting aside), so a merge with it is absolute.
CameraResponse simulated_response(const SensorModel& m);

// Exposure time that puts the median radiance at 18 % of full well (a meter's grey).
double metered_exposure(const Image& radiance, const SensorModel& m);

// One exposure of `radiance` for exposure_time seconds: an 8-bit BGR frame.
Frame expose(const Image& radiance, double exposure_time, const SensorModel& model,
             std::uint64_t seed);

// exposure_time_s at 0 EV and an EV list (-2, 0, 2) -> times t0 * 2^ev.
std::vector<double> bracket_times(double exposure_time_s, const std::vector<double>& evs);

// Exposes the radiance at each time and writes <stem>_<i>.png and their bracket sidecar
// (bracket.json) into out_dir; returns the bracket (file paths under out_dir).
Bracket write_simulated_bracket(const Image& radiance, const std::vector<double>& times,
                                const SensorModel& model, std::uint64_t seed,
                                const std::filesystem::path& out_dir, const std::string& stem);

}  // namespace tilf::capture
