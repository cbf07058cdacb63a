#include <tilf/render/object_renderer.hpp>

#include <algorithm>
#include <stdexcept>

namespace tilf {
namespace {

// The local scene: the objects (first, so that their surface indices are the objects' own),
// then the catcher surfaces with the room's materials, then the light models as emitters.
Scene make_local_scene(const Scene& room, const ObjectSet* objects, const std::vector<int>& catcher,
                       const std::vector<Light>& lights) {
  Scene sc;
  sc.name = room.name + (objects != nullptr ? " + " + objects->scene.name : " catcher");
  if (objects != nullptr) {
    sc.materials = objects->scene.materials;
    sc.material_names = objects->scene.material_names;
    sc.surfaces = objects->scene.surfaces;
  }
  const int offset = static_cast<int>(sc.materials.size());
  sc.materials.insert(sc.materials.end(), room.materials.begin(), room.materials.end());
  sc.material_names.insert(sc.material_names.end(), room.material_names.begin(),
                           room.material_names.end());
  for (const int i : catcher) {
    Surface s = room.surfaces[i];
    s.material += offset;
    sc.surfaces.push_back(std::move(s));
  }
  sc.lights = lights;
  return sc;
}

Scene room_only(const Scene& room) {
  Scene sc;
  sc.name = room.name;
  sc.surfaces = room.surfaces;
  sc.materials = room.materials;
  sc.material_names = room.material_names;
  return sc;
}

// Everything the constructor rejects, checked before any BVH is built: the catcher's room
// surface indices.
std::vector<int> validated_catcher(const Scene& room, const ObjectSet& objects,
                                   const Bounds3& region) {
  if (region.empty() || !is_finite(region.lo) || !is_finite(region.hi)) {
    throw std::invalid_argument(
        "object renderer: the capture region must be a finite, non-empty box");
  }
  check_objects_inside(objects, region);
  return catcher_surfaces(objects, room);
}

// The parameter interval [t0, t1] of the line origin + t·dir inside the box; false if none.
bool clip_to_box(const Ray& ray, const Bounds3& box, float& t0, float& t1) {
  t0 = -INFINITY;
  t1 = INFINITY;
  for (int k = 0; k < 3; ++k) {
    if (ray.dir[k] == 0.0f) {
      if (ray.origin[k] < box.lo[k] || ray.origin[k] > box.hi[k]) return false;
      continue;
    }
    const float inv = 1.0f / ray.dir[k];
    const float a = (box.lo[k] - ray.origin[k]) * inv, b = (box.hi[k] - ray.origin[k]) * inv;
    t0 = std::max(t0, std::min(a, b));
    t1 = std::min(t1, std::max(a, b));
  }
  return t0 <= t1;
}

}  // namespace

ObjectRenderer::ObjectRenderer(const EmbreeDevice& device, const Scene& room,
                               const ObjectSet& objects, std::vector<Light> lights,
                               const IncidentLight& incident, const Bounds3& region,
                               ObjectRenderOptions options)
    : region_(region),
      catcher_index_(validated_catcher(room, objects, region)),
      object_count_(static_cast<int>(objects.scene.surfaces.size())),
      room_catcher_(room.surfaces.size(), false),
      room_(device, room_only(room)),
      local_(device, make_local_scene(room, &objects, catcher_index_, lights)),
      catcher_(device, make_local_scene(room, nullptr, catcher_index_, lights)),
      incident_(incident),
      options_(options),
      local_tracer_(local_, incident, options.paths),
      catcher_tracer_(catcher_, incident, options.paths),
      dark_tracer_(local_, black_, options.paths) {
  for (const int i : catcher_index_)
    room_catcher_[i] = true;
}

ObjectRenderer::First ObjectRenderer::first(const Ray& ray, RayCounts& counts,
                                            bool room_or_nothing) const {
  First f;
  ++counts.closest;
  f.local = local_.intersect(ray);
  if (!f.local && !room_or_nothing && incident_.answers_anywhere()) {
    // Nothing local in front: the room view reads the ray itself, wherever it meets the room.
    f.kind = ViewKind::Room;
    return f;
  }
  ++counts.closest;
  f.room = room_.intersect(ray);
  if (f.local) {
    // A room wall in front hides the objects; the catcher is in both scenes and never hides.
    const bool wall_in_front = f.room && !room_catcher_[f.room->surface] && f.room->t < f.local->t;
    if (!wall_in_front) {
      f.kind = f.local->light >= 0                ? ViewKind::Light
               : f.local->surface < object_count_ ? ViewKind::Object
                                                  : ViewKind::Catcher;
      return f;
    }
  }
  f.kind = f.room ? ViewKind::Room : ViewKind::Nothing;
  return f;
}

ViewKind ObjectRenderer::view(const Ray& camera_ray) const {
  RayCounts ignored;
  return first(camera_ray, ignored, true).kind;
}

Rgb ObjectRenderer::room_view(const Ray& camera_ray, RayCounts* counts) const {
  RayCounts local;
  local.closest = 1;
  const Rgb out = room_view(camera_ray, room_.intersect(camera_ray), local);
  if (counts != nullptr) *counts += local;
  return out;
}

Rgb ObjectRenderer::room_view(const Ray& ray, const std::optional<Interaction>& room_hit,
                              RayCounts& counts) const {
  // An atlas holds the wall point the camera sees, however far it is from the region.
  if (incident_.answers_anywhere()) return incident_.radiance(ray);
  const float t_end = room_hit ? room_hit->t : INFINITY;
  float t0 = 0.0f, t1 = 0.0f;
  if (clip_to_box(ray, region_, t0, t1) && std::max(t0, 0.0f) <= std::min(t1, t_end)) {
    // The ray passes through the region before meeting the room: radiance is constant along
    // it in the free space there, so the lookup at its entry is what the camera sees.
    return incident_.radiance(Ray{ray.origin + std::max(t0, 0.0f) * ray.dir, ray.dir});
  }
  const Vec3 centre = 0.5f * (region_.lo + region_.hi);
  if (!room_hit) return incident_.radiance(Ray{centre, ray.dir});  // open scene: "at infinity"
  // The camera sees this room point from outside the region: look at the same point from
  // inside it (a diffuse wall looks the same from everywhere).
  const Vec3 x = room_hit->p;
  Vec3 q = centre;
  ++counts.occlusion;
  if (room_.occluded(q, x)) q = glm::clamp(x, region_.lo, region_.hi);
  const Vec3 d = x - q;
  const float len = glm::length(d);
  return incident_.radiance(Ray{q, len > 0.0f ? d / len : ray.dir});
}

Rgb ObjectRenderer::differential_catcher(const Ray& camera_ray, const Rgb& room, Rng& rng,
                                         RayCounts& counts) const {
  // (objects + catcher) − (catcher alone), from the same random numbers, so that a path the
  // objects do not touch gives the same value twice and cancels. Far from the objects the
  // catcher is then the capture, noise-free. Whether a path touches them does not depend on
  // the incident light (paths branch on throughput only), so a dark trace finds out first and
  // untouched paths cost no lookups.
  Rng dark = rng;
  PathWatch watch{object_count_};
  (void)dark_tracer_.radiance(camera_ray, dark, &counts, &watch);
  if (!watch.touched) return room;
  Rng same = rng;
  const Rgb with = local_tracer_.radiance(camera_ray, rng, &counts);
  const Rgb without = catcher_tracer_.radiance(camera_ray, same, &counts);
  // Clamped: a shadow deeper than the captured radiance means the simulated catcher disagrees
  // with the capture there, and radiance cannot be negative.
  return glm::max(room + with - without, Rgb(0.0f));
}

ViewSample ObjectRenderer::sample(const Ray& camera_ray, Rng& rng, RayCounts* counts) const {
  RayCounts local;
  ViewSample s;
  if (!is_finite(camera_ray.origin) || !is_finite(camera_ray.dir)) {
    s.value = Rgb(NAN);  // dropped and counted below
  } else {
    const First f = first(camera_ray, local, false);
    s.kind = f.kind;
    switch (f.kind) {
      case ViewKind::Object:
        s.value = local_tracer_.radiance(camera_ray, rng, &local, nullptr, &s.direct);
        break;
      case ViewKind::Catcher:
        s.room = room_view(camera_ray, f.room, local);
        s.value = options_.differential ? differential_catcher(camera_ray, s.room, rng, local)
                                        : local_tracer_.radiance(camera_ray, rng, &local);
        break;
      case ViewKind::Light:
        s.value =
            options_.camera_sees_lights
                ? light_radiance(local_.scene().lights[f.local->light], f.local->p, -camera_ray.dir)
                : room_view(camera_ray, f.room, local);
        s.room = s.value;
        break;
      case ViewKind::Room:
      case ViewKind::Nothing:
        s.value = room_view(camera_ray, f.room, local);
        s.room = s.value;
        break;
    }
  }
  const auto valid = [](const Rgb& c) {
    return is_finite(c) && c.r >= 0.0f && c.g >= 0.0f && c.b >= 0.0f;
  };
  if (!valid(s.value)) {
    ++local.dropped;
    s.value = s.direct = Rgb(0.0f);
  }
  if (!valid(s.room)) s.room = Rgb(0.0f);
  if (counts != nullptr) *counts += local;
  return s;
}

}  // namespace tilf
