#pragma once
// A linear HDR photograph of a mirror ball, or through an equidistant fisheye, resampled to a
// lat-long probe in the room's frame (tilf/render/latlong.hpp), with a validity mask: a probe
// pixel is valid when every sample of it lands inside the circle and outside the masked cones
// (the ball's blind spot behind it, where the rim smears a wide solid angle into a few pixels;
// the camera and photographer, reflected around the direction back to the camera).
#include <tilf/capture/probe_mapping.hpp>
#include <tilf/render/image.hpp>

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <string>
#include <vector>

namespace tilf::capture {

enum class ProbeMapping { MirrorBall, Fisheye };
ProbeMapping parse_probe_mapping(const std::string& text);  // "mirror-ball" | "fisheye"

// A calibrated fisheye (OpenCV's cv::fisheye model, as cv::fisheye::calibrate gives it): camera
// matrix K = [fx 0 cx; 0 fy cy; 0 0 1] in pixels (OpenCV's convention: pixel centres at
// integers) and distortion D = k1..k4 of theta_d = theta (1 + k1 theta^2 + ... + k4 theta^8).
// Camera axes: x right, y down, z along the view direction.
struct FisheyeIntrinsics {
  double fx = 0.0, fy = 0.0, cx = 0.0, cy = 0.0;
  std::array<double, 4> d{0.0, 0.0, 0.0, 0.0};
};
// Reads {"K": [[fx, 0, cx], [0, fy, cy], [0, 0, 1]], "D": [k1, k2, k3, k4]}; throws
// std::runtime_error naming the file and the field ("camera.json: K[1][1]: must be a number").
FisheyeIntrinsics read_fisheye_intrinsics(const std::filesystem::path& path);

struct UnwrapSpec {
  ProbeMapping mapping = ProbeMapping::MirrorBall;
  Vec3 view_dir{0.0f, 0.0f, -1.0f};  // room frame: camera -> ball (fisheye: its optical axis)
  Vec3 up{0.0f, 1.0f, 0.0f};         // room frame: the photograph's up
  int width = 256, height = 128;     // lat-long, width = 2 height
  // The ball's (fisheye: the image circle's) circle; nullopt: detected (mirror ball) or the
  // circle inscribed in the frame (fisheye).
  std::optional<PixelCircle> circle;
  float fisheye_fov_deg = 180.0f;
  // Fisheye: the calibrated model instead of the equidistant image circle (`circle` unused);
  // fisheye_fov_deg still bounds the valid field.
  std::optional<FisheyeIntrinsics> intrinsics;
  float blind_spot_deg = 30.0f;   // mirror ball: half-angle of the masked cone behind the ball
  float camera_cone_deg = 10.0f;  // mirror ball: half-angle of the masked cone towards the camera
  float reflectance = 1.0f;       // mirror ball: the coating's, divided out
  // Mirror ball: camera to ball centre in ball radii for the perspective model; 0: orthographic
  // (a distant camera or a long lens).
  float ball_distance = 0.0f;
  // Samples per probe pixel along each axis, box-filtered: a probe pixel near the ball's rim spans
  // many photo pixels, and 2x2 samples aliased the panels' edges (bench_probe_capture: the atlas
  // ILF from recovered probes 1.70x the ideal-probe one at 2, 1.48x at 6, 1.47x at 8).
  int supersample = 6;
};

struct UnwrappedProbe {
  Image image;                      // lat-long, room frame; 0 where masked
  std::vector<std::uint8_t> valid;  // per pixel: 1 measured, 0 masked
  PixelCircle circle;               // as used
  double valid_fraction = 0.0;      // of the sphere's solid angle
  // Mirror ball: the angle from the direction back to the camera up to which the photograph
  // resolves the probe (mirror_ball_resolved_deg), and the valid field's (180 - blind spot).
  double resolved_deg = 180.0, field_deg = 180.0;
};

// Empty when the photograph resolves the probe over its valid field; otherwise a warning for
// the user naming the ball radius that would (the photograph undersamples the ball's rim: the
// probe blurs there, and an ILF built from 192-pixel photographs of a ball filling 90 % of the
// frame held 1.56x the error of one from ideal probes, 1.35x from 384-pixel ones; see
// docs/capture.md).
std::string resolution_warning(const UnwrappedProbe& probe, const std::string& name);

// The mirror ball's circle in a photograph: a Hough circle on the log-luminance image, a
// robust least-squares fit to edge points along radial lines, then a sub-pixel fit of the rim
// as a step of pixel area between a smooth background and the ball (probe_unwrap.cpp).
// Throws std::runtime_error naming `name` when no ball is found.
PixelCircle detect_ball(const Image& photo, const std::string& name);

// Throws std::invalid_argument naming `name` when the circle does not fit inside the photograph
// or the spec is out of range.
UnwrappedProbe unwrap_probe(const Image& photo, const UnwrapSpec& spec, const std::string& name);

// Several photographs of one probe position (two balls from view directions about 90° apart):
// each probe pixel is the solid-angle-weighted mean of the photographs that see it validly, so
// one ball's blind spot is filled by the other's view. All share the spec's size.
UnwrappedProbe merge_unwrapped(const std::vector<UnwrappedProbe>& views);

// The mask beside a probe: "probe.exr" -> "probe.mask.png" (8-bit gray, 255 valid, 0 masked).
std::filesystem::path probe_mask_path(const std::filesystem::path& probe_image);
void write_probe_mask(const std::filesystem::path& path, const std::vector<std::uint8_t>& valid,
                      int width, int height);
// Throws std::runtime_error naming the file when it is unreadable or not width x height.
std::vector<std::uint8_t> read_probe_mask(const std::filesystem::path& path, int width, int height);

}  // namespace tilf::capture
