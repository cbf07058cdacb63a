#include <tilf/render/camera.hpp>

#include <stdexcept>

namespace tilf {

Camera Camera::look_at(const Vec3& eye, const Vec3& target, const Vec3& up, float fov_y_radians) {
  const Vec3 back = glm::normalize(eye - target);
  const Vec3 right = glm::normalize(glm::cross(up, back));
  if (!is_finite(back) || !is_finite(right)) {
    throw std::invalid_argument("camera: eye, target and up must span a frame");
  }
  Camera cam;
  cam.type = CameraType::Perspective;
  cam.position = eye;
  cam.orientation = Mat3(right, glm::cross(back, right), back);
  cam.fov_y = fov_y_radians;
  return cam;
}

Camera Camera::probe(const Vec3& position, const Mat3& orientation) {
  Camera cam;
  cam.type = CameraType::Equirect;
  cam.position = position;
  cam.orientation = orientation;
  return cam;
}

Ray Camera::generate(const Vec2& film, float aspect) const {
  return FilmRays(*this, aspect)(film);
}

FilmRays::FilmRays(const Camera& camera, float aspect) : camera_(camera), aspect_(aspect) {
  if (camera.type == CameraType::Perspective) tan_half_fov_ = std::tan(0.5f * camera.fov_y);
}

}  // namespace tilf
