#pragma once
// The geometry of the two probe photographs tilf unwraps, in one place for the unwrap and the
// camera simulator. Image points are normalised to the circle of the ball or fisheye: q = (p -
// centre) / radius, q.x right, q.y down, |q| <= 1 inside.
//   mirror ball (orthographic): the camera looks along `forward` (from the camera to the ball);
//     the ball's normal at q is n = q.x right - q.y up - sqrt(1 - |q|^2) forward, and the room
//     direction seen there is forward reflected about n;
//   equidistant fisheye: the angle from `forward` grows linearly with |q|, reaching fov / 2 on
//     the circle.
#include <tilf/render/math.hpp>

#include <optional>
#include <string>

namespace tilf::capture {

// A circle in an image, in pixels: centre (pixel centres at +0.5) and radius.
struct PixelCircle {
  float cx = 0.0f, cy = 0.0f, r = 0.0f;
};

// A camera's axes in the room frame: forward (the view direction), right and up (image up).
struct ViewFrame {
  Vec3 forward{0.0f, 0.0f, -1.0f};
  Vec3 right{1.0f, 0.0f, 0.0f};
  Vec3 up{0.0f, 1.0f, 0.0f};
  // Throws std::invalid_argument naming `option` when view and up are zero or parallel.
  static ViewFrame from(const Vec3& view_dir, const Vec3& up, const std::string& option);
};

// Room direction reflected at normalised point q of an orthographic mirror ball (|q| <= 1).
Vec3 mirror_ball_direction(const ViewFrame& frame, const Vec2& q);
// The normalised point that reflects room direction d (unit); nullopt only for d = forward
// (the point behind the ball, on its rim).
std::optional<Vec2> mirror_ball_point(const ViewFrame& frame, const Vec3& d);

// The same for a perspective camera at `distance` ball radii from the ball's centre (> 1): the
// silhouette's rays graze the ball at asin(1 / distance) from the view axis. The inverse is
// solved by fixed-point steps on the orthographic inverse (a few suffice: the two models differ
// by about that angle).
Vec3 mirror_ball_direction(const ViewFrame& frame, const Vec2& q, float distance);
std::optional<Vec2> mirror_ball_point(const ViewFrame& frame, const Vec3& d, float distance);

// How sharp a mirror-ball photograph can make a lat-long probe of `probe_width` pixels. The
// ball squeezes the room towards its rim: at angle theta from the direction back to the camera
// (orthographic model) one photo pixel spans 2 / (r cos(theta / 2)) radians for a ball of
// radius r pixels. The probe is resolved where that is at most half a probe pixel (pi / width):
// beyond, a probe pixel is interpolated from fewer than two photo pixels across and blurs.
// The angle (degrees, 0 when not even the centre is resolved) up to which a ball of
// `ball_radius_px` resolves the probe:
double mirror_ball_resolved_deg(double ball_radius_px, int probe_width);
// The ball radius in photo pixels that resolves the probe up to `field_deg` (< 180) from the
// direction back to the camera: 2.46 x the probe's width for a 30° blind spot (field 150°).
double mirror_ball_radius_needed(double field_deg, int probe_width);

// Room direction at normalised point q of an equidistant fisheye of full field fov (radians).
Vec3 fisheye_direction(const ViewFrame& frame, const Vec2& q, float fov);
// The normalised point that sees direction d (unit); nullopt outside the field of view.
std::optional<Vec2> fisheye_point(const ViewFrame& frame, const Vec3& d, float fov);

}  // namespace tilf::capture
