#include <tilf/render/onb.hpp>
#include <tilf/render/path_tracer.hpp>
#include <tilf/render/sampling.hpp>

#include <algorithm>

namespace tilf {
namespace {

// Moves a surface point off the surface, to the side of the direction about to be traced.
Vec3 offset_origin(const Vec3& p, const Vec3& ng, const Vec3& dir, float eps) {
  const float scale = eps * (1.0f + max_component(glm::abs(p)));
  return p + (glm::dot(dir, ng) > 0.0f ? ng : -ng) * scale;
}

bool is_black(const Rgb& c) {
  return c.r <= 0.0f && c.g <= 0.0f && c.b <= 0.0f;
}

}  // namespace

PathTracer::PathTracer(const RenderScene& scene, const IncidentLight& incident,
                       PathTracerOptions options)
    : scene_(scene), incident_(incident), options_(options) {
  const auto& lights = scene_.scene().lights;
  float total = 0.0f;
  for (const Light& l : lights) {
    total += std::max(0.0f, light_power(l));
    light_cdf_.push_back(total);
  }
  if (total <= 0.0f) {
    // No light emits: keep a uniform choice so that pmfs stay well defined.
    for (std::size_t i = 0; i < light_cdf_.size(); ++i)
      light_cdf_[i] = static_cast<float>(i + 1);
    total = static_cast<float>(light_cdf_.size());
  }
  for (float& c : light_cdf_)
    c /= total;
}

int PathTracer::choose_light(float u, float& pmf) const {
  if (light_cdf_.empty()) {
    pmf = 0.0f;
    return -1;
  }
  const auto it = std::upper_bound(light_cdf_.begin(), light_cdf_.end(), u);
  const int i =
      std::min(static_cast<int>(it - light_cdf_.begin()), static_cast<int>(light_cdf_.size()) - 1);
  pmf = light_pmf(i);
  return i;
}

float PathTracer::light_pmf(int i) const {
  return light_cdf_[i] - (i > 0 ? light_cdf_[i - 1] : 0.0f);
}

Rgb PathTracer::radiance(const Ray& camera_ray, Rng& rng, RayCounts* counts, PathWatch* watch,
                         Rgb* direct) const {
  RayCounts local;
  const Scene& sc = scene_.scene();
  const float eps = scene_.epsilon();
  Rgb radiance(0.0f);
  Rgb first_surface(0.0f);  // what reached the first surface straight from an emitter
  Rgb beta(1.0f);
  Ray ray = camera_ray;
  bool specular = true;  // the previous vertex was the camera or a delta lobe
  float prev_pdf = 0.0f;
  Vec3 prev_p(0.0f);

  for (int depth = 0;; ++depth) {
    ++local.closest;
    const auto hit = scene_.intersect(ray);
    if (!hit) {
      radiance += beta * incident_.radiance(ray);
      break;
    }
    if (watch != nullptr && hit->surface >= 0 && hit->surface < watch->watched)
      watch->touched = true;
    const Vec3 wo = -ray.dir;
    if (hit->light >= 0) {
      const Light& l = sc.lights[hit->light];
      const Rgb le = light_radiance(l, hit->p, wo);
      Rgb add(0.0f);
      if (depth == 0) {
        if (options_.camera_sees_lights) add = beta * le;
      } else if (specular || options_.strategy == LightStrategy::BsdfOnly) {
        add = beta * le;
      } else if (options_.strategy == LightStrategy::Mis) {
        const float nee_pdf = light_pmf(hit->light) * light_pdf(l, prev_p, hit->p);
        add = beta * le * power_heuristic(prev_pdf, nee_pdf);
      }
      radiance += add;
      if (depth <= 1) first_surface += add;
      break;  // emitters do not reflect
    }
    if (depth >= options_.max_depth) break;

    // Two-sided shading: both normals face the viewer.
    Vec3 ng = hit->ng, ns = hit->ns;
    if (glm::dot(ng, wo) < 0.0f) ng = -ng;
    if (glm::dot(ns, ng) < 0.0f) ns = -ns;
    const Onb frame = Onb::from_normal(ns);
    const Vec3 wo_local = frame.to_local(wo);
    const Material& mat = *hit->material;
    const Rgb emitted = beta * mat.emission(hit->uv);
    radiance += emitted;
    if (depth == 0) first_surface += emitted;

    if (!mat.is_delta() && options_.strategy != LightStrategy::BsdfOnly && !sc.lights.empty()) {
      float pmf = 0.0f;
      const int li = choose_light(rng.uniform(), pmf);
      const Vec2 u = rng.uniform2();
      const LightSample ls = pmf > 0.0f ? sample_light(sc.lights[li], hit->p, u) : LightSample{};
      if (ls.pdf > 0.0f && !is_black(ls.radiance) && glm::dot(ls.wi, ng) > 0.0f) {
        const Vec3 wi_local = frame.to_local(ls.wi);
        const Rgb f = mat.eval(wo_local, wi_local, hit->uv);
        if (!is_black(f)) {
          ++local.occlusion;
          const bool blocked = scene_.occluded(offset_origin(hit->p, ng, ls.wi, eps), ls.point);
          if (blocked && watch != nullptr) watch->touched = true;
          if (!blocked) {
            const float light_pdf_total = pmf * ls.pdf;
            const float w =
                options_.strategy == LightStrategy::Mis
                    ? power_heuristic(light_pdf_total, mat.pdf(wo_local, wi_local, hit->uv))
                    : 1.0f;
            const Rgb add = beta * f * ls.radiance * (w / light_pdf_total);
            radiance += add;
            if (depth == 0) first_surface += add;
          }
        }
      }
    }

    const float u_lobe = rng.uniform();
    const auto bs = mat.sample(wo_local, hit->uv, u_lobe, rng.uniform2());
    if (!bs) break;
    const Vec3 wi = frame.to_world(bs->wi);
    if (glm::dot(wi, ng) <= 0.0f) break;  // reflection only: below the geometric surface
    beta *= bs->weight;
    specular = bs->delta;
    prev_pdf = bs->pdf;
    prev_p = hit->p;
    ray = Ray{offset_origin(hit->p, ng, wi, eps), wi};

    if (depth + 1 >= options_.rr_start_depth) {
      const float q = std::min(0.95f, max_component(beta));
      if (!(q > 0.0f) || rng.uniform() >= q) break;
      beta /= q;
    }
  }
  if (!is_finite(radiance) || radiance.r < 0.0f || radiance.g < 0.0f || radiance.b < 0.0f) {
    ++local.dropped;
    radiance = Rgb(0.0f);
    first_surface = Rgb(0.0f);
  }
  if (counts != nullptr) *counts += local;
  if (direct != nullptr) *direct = glm::clamp(first_surface, Rgb(0.0f), radiance);
  return radiance;
}

}  // namespace tilf
