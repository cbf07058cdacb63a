#pragma once
// Cameras generate primary rays from film coordinates in [0,1)^2 (x right, y down).
#include <tilf/render/latlong.hpp>
#include <tilf/render/math.hpp>
#include <tilf/render/ray.hpp>

namespace tilf {

enum class CameraType { Perspective, Equirect };

struct Camera {
  CameraType type = CameraType::Perspective;
  Vec3 position{0.0f};
  // Columns: camera right, up and backward axes in the scene frame (a rotation). The
  // perspective camera looks along -column 2; the equirect camera maps lat-long directions
  // through this rotation (identity: the scene frame).
  Mat3 orientation{1.0f};
  float fov_y = glm::radians(45.0f);  // perspective, radians

  static Camera look_at(const Vec3& eye, const Vec3& target, const Vec3& up, float fov_y_radians);
  static Camera probe(const Vec3& position, const Mat3& orientation = Mat3(1.0f));

  // aspect = width / height of the film.
  Ray generate(const Vec2& film, float aspect) const;
};

// A camera's rays for one film aspect, with what generate() derives on every call (the
// perspective's tangent) computed once: the same rays bit for bit. The Camera must outlive it.
class FilmRays {
 public:
  FilmRays(const Camera& camera, float aspect);
  // Inline below: a frame asks it for every sample.
  Ray operator()(const Vec2& film) const;

 private:
  const Camera& camera_;
  float aspect_;
  float tan_half_fov_ = 0.0f;  // perspective
};

inline Ray FilmRays::operator()(const Vec2& film) const {
  Vec3 local;
  if (camera_.type == CameraType::Equirect) {
    local = latlong_direction(film);
  } else {
    const float h = tan_half_fov_;
    // Normalised once, after the rotation (which keeps lengths).
    local = Vec3((2.0f * film.x - 1.0f) * aspect_ * h, (1.0f - 2.0f * film.y) * h, -1.0f);
  }
  return Ray{camera_.position, glm::normalize(camera_.orientation * local)};
}

}  // namespace tilf
