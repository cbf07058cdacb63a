// SLF stage 5, matching: fitted lights to the lights a scene declares, each model completed
// with what the probes could not observe (match_lights in slf.hpp).
#include <tilf/ilf/slf.hpp>

#include <algorithm>
#include <cmath>
#include <vector>

#include "slf_plane_fit.hpp"
#include "slf_shape_fit.hpp"

namespace tilf::ilf {

void match_lights(std::vector<FittedLight>& fits, std::span<const Light> scene_lights,
                  float max_distance) {
  struct Pair {
    float d;
    std::size_t f, s;
  };
  std::vector<Pair> pairs;
  for (std::size_t i = 0; i < fits.size(); ++i) {
    for (std::size_t j = 0; j < scene_lights.size(); ++j) {
      const float d = glm::length(fits[i].model.position - scene_lights[j].position);
      if (std::isfinite(d) && d <= max_distance) pairs.push_back({d, i, j});
    }
  }
  std::stable_sort(pairs.begin(), pairs.end(),
                   [](const Pair& a, const Pair& b) { return a.d < b.d; });
  std::vector<char> fit_used(fits.size(), 0), scene_used(scene_lights.size(), 0);
  for (const Pair& p : pairs) {
    if (fit_used[p.f] || scene_used[p.s]) continue;
    fit_used[p.f] = scene_used[p.s] = 1;
    FittedLight& f = fits[p.f];
    const Light& s = scene_lights[p.s];
    Light m = f.model;
    const LightType fitted = m.type;
    m.id = s.id;
    if (!f.type_observed) m.type = s.type;
    const bool same_type = m.type == fitted;
    const bool orientation_known = same_type && f.orientation_observed;
    if (!orientation_known && s.type != LightType::Point) {
      m.direction = s.direction;
      m.tangent = s.tangent;
    }
    const std::vector<slf::Obs> obs = slf::observations(f);
    switch (m.type) {
      case LightType::Point:
      case LightType::Spot:
        if (!(same_type && f.size_observed) && s.type != LightType::Rect) m.radius = s.radius;
        if (m.type == LightType::Spot && s.type == LightType::Spot) {
          // The cone's exact edge and fade are not observable (only bracketed by the probes).
          m.cone_angle = s.cone_angle;
          m.falloff = s.falloff;
        }
        break;
      case LightType::Rect: {
        m.two_sided = s.type == LightType::Rect ? s.two_sided : m.two_sided;
        if (!(same_type && f.orientation_observed && f.size_observed)) {
          // Re-measure the size on the declared plane when the blobs show the shape.
          const slf::PlaneFit pf = slf::plane_fit(obs, m.position, m.direction);
          const bool resolved = std::all_of(f.blobs.begin(), f.blobs.end(),
                                            [](const LightBlob& b) { return b.resolved; });
          if (pf.ok && resolved) {
            m.position +=
                static_cast<float>(pf.mean.x) * pf.e1 + static_cast<float>(pf.mean.y) * pf.e2;
            slf::rect_size_from(slf::plane_fit(obs, m.position, m.direction), m,
                                s.type == LightType::Rect ? &s.tangent : nullptr);
          } else if (s.type == LightType::Rect) {
            m.width = s.width;
            m.height = s.height;
          }
        }
        break;
      }
    }
    m.direction = glm::normalize(m.direction);
    if (const auto e = slf::fit_emission(m, obs)) m.emission = *e;
    f.model = m;
    f.matched_id = s.id;
    f.match_distance = p.d;
  }
}

}  // namespace tilf::ilf
