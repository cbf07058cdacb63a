#include <tilf/ilf/hemisphere_map.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/render/latlong.hpp>

#include <tbb/parallel_for.h>
#include <algorithm>
#include <stdexcept>

namespace tilf::ilf {

Image slice_at(const Ilf& ilf, const Vec3& at, int width, int height, bool draw_lights) {
  if (width <= 0 || height <= 0) throw std::invalid_argument("slice: width and height must be > 0");
  if (!is_finite(at)) throw std::invalid_argument("slice: the point must be finite");
  Image img(width, height);
  tbb::parallel_for(0, height, [&](int y) {
    for (int x = 0; x < width; ++x) {
      const Vec3 dir = latlong_direction(Vec2((x + 0.5f) / width, (y + 0.5f) / height));
      Rgb value = ilf.lookup(at, dir, !draw_lights);
      if (draw_lights) {
        float nearest = INFINITY;
        for (const Light& l : ilf.lights) {
          const float t = intersect_emitter(l, Ray{at, dir});
          if (t < nearest) {
            nearest = t;
            value = light_radiance(l, at + t * dir, -dir);
          }
        }
      }
      img.at(x, y) = value;
    }
  });
  return img;
}

Image face_slice(const Ilf& ilf, int face, float theta, float phi) {
  if (face < 0 || face >= kFaceCount) throw std::invalid_argument("face slice: no such face");
  if (!(theta >= 0.0f && theta <= 0.5f * kPi) || !std::isfinite(phi)) {
    throw std::invalid_argument("face slice: theta must be in [0, 90] degrees and phi finite");
  }
  const Layout& l = ilf.layout;
  const Vec3 local(std::sin(theta) * std::cos(phi), std::sin(theta) * std::sin(phi),
                   std::cos(theta));
  if (ilf.atlas != nullptr) {  // the atlas has no cells: look up at the layout's cell centres
    const FaceFrame fr = l.frame(face);
    const Vec3 dir = glm::normalize(local.x * fr.u + local.y * fr.v + local.z * fr.normal);
    Image img(l.cells[face].x, l.cells[face].y);
    for (int j = 0; j < img.height; ++j)
      for (int i = 0; i < img.width; ++i)
        img.at(i, j) = ilf.lookup(l.cell_center(face, i, j), dir, false);
    return img;
  }
  const Vec2 s = hemisphere_to_square(local);
  const int a = std::min(static_cast<int>(s.x * l.dir_res), l.dir_res - 1);
  const int b = std::min(static_cast<int>(s.y * l.dir_res), l.dir_res - 1);
  Image img(l.cells[face].x, l.cells[face].y);
  for (int j = 0; j < img.height; ++j) {
    for (int i = 0; i < img.width; ++i)
      img.at(i, j) = ilf.table[l.index(face, i, j, a, b)];
  }
  return img;
}

}  // namespace tilf::ilf
