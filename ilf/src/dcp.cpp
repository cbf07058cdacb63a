// Dynamic Change Propagation (DESIGN.md §5, docs/dcp.md): the precompute as a short list of
// stages (dcp_lights, albedo_fit, emission_calibration), then one response per light.
#include <tilf/ilf/dcp.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>

#include "albedo_fit.hpp"
#include "dcp_lights.hpp"
#include "emission_calibration.hpp"

namespace tilf::ilf {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

}  // namespace

struct Dcp::State {
  DcpOptions options;
  EmbreeDevice device;
  std::unique_ptr<RenderScene> room;  // surfaces only: lights are models, not geometry
  Bounds3 room_bounds;
  std::vector<UPoint> upoints;
  FormFactors g;
  Clusters clusters;
  std::vector<Rgb> albedo;
  std::vector<Rgb> observed;
  Scene lights;  // the lights present, with their state
  // Every light the DCP has a response for, as last applied: the present ones and those removed
  // since (kept, so that a version before a removal costs no rays). Parallel to responses.
  std::vector<Light> models;
  std::shared_ptr<const CaptureViews> views;
  std::vector<SnapshotFields> responses;  // per model, at unit state
  std::shared_ptr<SnapshotBase> base;
  std::shared_ptr<const SnapshotFields> radiance;
  DcpPrecomputeReport report;
  std::map<std::string, Rgb> scale_at_capture;  // per light id, its scale under the capture state
  std::map<std::string, std::uint64_t> capture_index;  // per light id, its place at capture

  const Light* model(const std::string& id) const {
    const auto it =
        std::find_if(models.begin(), models.end(), [&](const Light& l) { return l.id == id; });
    return it == models.end() ? nullptr : &*it;
  }
  std::size_t model_index(const std::string& id) const {
    return static_cast<std::size_t>(model(id) - models.data());
  }
  // A light's response is seeded by its id alone, so that it is the same whatever the lights
  // beside it: a capture light by its place at capture, an added one by a hash of its id.
  std::uint64_t seed_index(const std::string& id) const {
    const auto it = capture_index.find(id);
    return it != capture_index.end() ? it->second : std::hash<std::string>{}(id);
  }

  // The model radiance light alone produces at unit state: its direct irradiance at the
  // UPoints, solved for every bounce, and every bounce as the capture's pixels see it (the
  // first from the pixels' own wall points, the later ones gathered from the UPoints).
  SnapshotFields response(const Light& light, std::uint64_t index, DcpResult* result) const {
    DirectStats st, sv;
    const std::uint64_t seed = Rng::mix(options.seed ^ index);
    const std::vector<Rgb> e =
        direct_irradiance(light, upoints, *room, options.light_samples, seed, &st);
    SnapshotFields out;
    const int b = solve_radiance(g, &clusters, albedo, e, options.solve, out.total);
    out.pixels = views->gather(dcp::later_bounces(out.total, albedo, e));
    const std::vector<Rgb> first =
        views->first_bounce(light, *room, options.light_samples, seed, &sv);
    for (std::size_t p = 0; p < first.size(); ++p)
      out.pixels[p] += first[p];
    if (result != nullptr) {
      result->bounces = std::max(result->bounces, b);
      result->rays += st.rays + sv.rays;
      result->upoints_updated += st.lit;
      result->upoints_skipped += st.skipped;
      result->view_pixels_updated += sv.lit;
      result->view_pixels_skipped += sv.skipped;
    }
    return out;
  }

  // Σ state × response, over the lights of `at` (the present ones, or a prediction's) in their
  // order, `replaced` standing in for the responses of the lights it names.
  std::shared_ptr<const SnapshotFields> sum_responses(
      const Scene& at, const std::map<std::string, SnapshotFields>& replaced = {}) const {
    auto out = std::make_shared<SnapshotFields>();
    out->total.assign(upoints.size(), Rgb(0.0f));
    out->pixels.assign(views->pixel_count(), Rgb(0.0f));
    for (const Light& light : at.lights) {
      const Rgb sc = dcp::state_scale(light);
      if (sc == Rgb(0.0f)) continue;
      const auto it = replaced.find(light.id);
      const SnapshotFields& r =
          it != replaced.end() ? it->second : responses[model_index(light.id)];
      for (std::size_t k = 0; k < r.total.size(); ++k)
        out->total[k] += sc * r.total[k];
      for (std::size_t p = 0; p < r.pixels.size(); ++p)
        out->pixels[p] += sc * r.pixels[p];
    }
    return out;
  }

  // The albedo from the capture (albedo_fit.hpp), the lights' emission calibrated on the way
  // (emission_calibration.hpp).
  std::vector<Rgb> fit_albedo(const Ilf& ilf, CaptureViews& capture_views,
                              const UPointObservation& obs) {
    dcp::AlbedoFit fit({ilf, *base, capture_views, upoints, obs, g, clusters, *room, options},
                       lights, report);
    fit.pass();
    fit.fill_unobserved();
    if (options.calibrate_emission && !capture_views.empty() && !fit.first.empty())
      dcp::calibrate_emission(fit);
    fit.pass();
    report.observed = static_cast<std::size_t>(std::count(fit.seen.begin(), fit.seen.end(), 1));
    fit.refit_against_blur();
    return std::move(fit.albedo);
  }

  // One response per light at unit state, their sum under the captured state.
  void add_responses() {
    for (std::size_t l = 0; l < lights.lights.size(); ++l) {
      DcpResult r;
      responses.push_back(response(lights.lights[l], l, &r));
      report.bounces = std::max(report.bounces, r.bounces);
      report.rays += r.rays;
    }
    models = lights.lights;
    radiance = sum_responses(lights);
    base->at_capture = *radiance;
    for (std::size_t l = 0; l < lights.lights.size(); ++l) {
      scale_at_capture.emplace(lights.lights[l].id, dcp::state_scale(lights.lights[l]));
      capture_index.emplace(lights.lights[l].id, l);
    }
  }

  // After the albedo fit, an entry the capture's views read needs its UPoint links no more,
  // and a table entry's wall is its hit record's where that names the same one: the links
  // keep the others only (the entries that saw a lamp; issue 22: 60 MB of the studio's table).
  void keep_needed_links(const Ilf& ilf, const CaptureViews& capture_views) {
    EntryLinks& links = base->links;
    links.keep_only([&](std::size_t e) {
      if (!links.has_links(e)) return false;  // read as captured: nothing to keep
      if (!capture_views.viewed(e)) return true;
      if (ilf.atlas != nullptr) return false;  // texels are read at their own centres
      const HitRecord& h = ilf.hits[e];
      return h.kind != HitKind::Wall || h.distance != links.distance(e) ||
             h.surface != links.surface(e);
    });
  }

  void report_views() {
    report.view_pixels = views->pixel_count();
    report.view_points = views->wall_points();
    report.view_subsamples = views->empty() ? 0 : views->subsamples();
    report.viewed_entries = views->viewed_entries();
    report.own_view_entries = views->own_view_entries();
    report.masked_entries = views->masked_entries();
    report.unseen_entries = views->unseen_entries();
    report.upoints = upoints.size();
    report.linked_entries = base->links.linked;
  }

  void check_light(const Light& l, const std::string& field, DcpResult& result,
                   dcp::LightChecks checks = {}) const {
    dcp::check_light(l, field, *room, room_bounds, result, checks);
  }

  // A new light is checked whole, and may not be larger than the room (its closed forms
  // would not be finite).
  void check_added(const Light& l, const std::string& field, DcpResult& result) const {
    const bool rect = l.type == LightType::Rect;
    const float size = rect ? std::max(l.width, l.height) : l.radius;
    if (!(size > 0.0f && size <= glm::length(room_bounds.hi - room_bounds.lo))) {
      throw DcpError(field + (rect ? ".width" : ".radius"),
                     "light '" + l.id + "': its size must be > 0 and within the room's");
    }
    check_light(l, field, result);
  }
};

Dcp::Dcp(std::shared_ptr<const Ilf> ilf, const Scene& room, const LightState& capture_state,
         const DcpOptions& options)
    : s_(std::make_unique<State>()) {
  const auto t0 = Clock::now();
  if (ilf == nullptr) throw std::invalid_argument("DCP: no ILF");
  State& s = *s_;
  s.options = options;
  // The form factors are dense: 16384 UPoints hold 1 GiB of them.
  if (options.upoints < 16 || options.upoints > 16384)
    throw DcpError("upoints", "DCP: upoints must be in [16, 16384]");
  Scene geometry = room;
  geometry.lights.clear();
  s.room_bounds = geometry.bounds();
  s.room = std::make_unique<RenderScene>(s.device, std::move(geometry));
  s.lights = dcp::models_at_capture(ilf->lights, room, capture_state);
  const auto stage_done = [&options] {
    if (options.progress != nullptr) options.progress->advance();
  };
  if (options.progress != nullptr) options.progress->expect(6);

  s.upoints = sample_upoints(s.room->scene(), options.upoints, options.seed);
  s.base = std::make_shared<SnapshotBase>();
  s.base->ilf = ilf;
  s.base->links = ilf->atlas != nullptr ? link_texels(*ilf->atlas, s.upoints)
                                        : link_entries(ilf->layout, *s.room, s.upoints);
  stage_done();
  auto views = options.view_subsamples > 0 ? std::make_shared<CaptureViews>(
                                                 *ilf, *s.room, s.base->links,
                                                 options.view_subsamples, options.max_view_points)
                                           : std::make_shared<CaptureViews>();
  const UPointObservation obs = observe_upoints(*ilf, s.base->links, s.upoints.size(),
                                                [&](std::size_t e) { return views->unseen(e); });
  s.observed = obs.radiance;
  stage_done();
  s.g = FormFactors(s.upoints, *s.room, options.form_factor_samples, options.seed);
  stage_done();
  s.clusters = Clusters(s.upoints, s.g, options.cluster_size, options.seed);
  s.report.clusters = s.clusters.size();
  s.report.rays = s.g.rays() + ilf->sample_count();

  views->link_upoints(s.upoints);
  stage_done();
  s.albedo = s.fit_albedo(*ilf, *views, obs);
  views->set_albedo(s.albedo);
  views->drop_point_links();
  s.keep_needed_links(*ilf, *views);
  s.views = views;
  s.base->views = views;
  stage_done();
  s.add_responses();
  stage_done();
  s.report_views();
  s.report.seconds = seconds_since(t0);
}

Dcp::~Dcp() = default;

// What making the lights `next` gives, without changing anything: the validated lights, and
// the responses of the lights that are new or moved (the others keep theirs).
struct Dcp::Prediction {
  Scene next;
  std::map<std::string, SnapshotFields> computed;  // by light id
  bool changed = false;  // the radiance differs: a response, a scale or the set of lights
  DcpResult result;
};

Dcp::Prediction Dcp::predict_state(Scene next, const LightState* state) const {
  const State& s = *s_;
  Prediction p;
  p.next = std::move(next);
  std::map<std::string, std::size_t> field_of;  // errors name the change's index, if any
  for (std::size_t i = 0; state != nullptr && i < state->lights.size(); ++i)
    field_of.emplace(state->lights[i].id, i);
  std::vector<std::size_t> compute;
  for (std::size_t l = 0; l < p.next.lights.size(); ++l) {
    const Light& now = p.next.lights[l];
    const Light* before = s.model(now.id);
    const auto f = field_of.find(now.id);
    const std::string field = "lights[" + std::to_string(f != field_of.end() ? f->second : l) + "]";
    const bool present = s.lights.find_light(now.id) != nullptr;
    if (before == nullptr) {
      s.check_added(now, field, p.result);
      compute.push_back(l);
      ++p.result.lights_added;
    } else if (!dcp::same_geometry(now, *before)) {
      s.check_light(now, field, p.result, dcp::changed_aspects(now, *before));
      compute.push_back(l);
      ++(present ? p.result.lights_moved : p.result.lights_added);
    } else if (!present || !dcp::same_scale(now, *before)) {
      s.check_light(now, field, p.result, dcp::changed_aspects(now, *before));
      ++(present ? p.result.lights_rescaled : p.result.lights_added);
    } else {
      ++p.result.lights_unchanged;
    }
  }
  for (const Light& l : s.lights.lights)
    if (p.next.find_light(l.id) == nullptr) ++p.result.lights_removed;
  for (const std::size_t l : compute) {  // everything is valid: compute
    const Light& light = p.next.lights[l];
    p.computed.emplace(light.id, s.response(light, s.seed_index(light.id), &p.result));
  }
  // The same lights in another order sum in another order.
  const bool reordered = !std::equal(p.next.lights.begin(), p.next.lights.end(),
                                     s.lights.lights.begin(), s.lights.lights.end(),
                                     [](const Light& a, const Light& b) { return a.id == b.id; });
  p.changed = reordered || !compute.empty() || p.result.lights_rescaled > 0 ||
              p.result.lights_added > 0 || p.result.lights_removed > 0;
  return p;
}

Dcp::Prediction Dcp::predict_change(const LightState& state) const {
  Scene next = s_->lights;
  apply_light_state(next, state);  // unknown ids and zero directions: SceneError, no change
  return predict_state(std::move(next), &state);
}

DcpResult Dcp::commit(Prediction p) {
  State& s = *s_;
  for (auto& [id, response] : p.computed) {
    if (s.model(id) == nullptr) {
      s.models.push_back(*p.next.find_light(id));
      s.responses.push_back(std::move(response));
    } else {
      s.responses[s.model_index(id)] = std::move(response);
    }
  }
  for (const Light& l : p.next.lights)
    s.models[s.model_index(l.id)] = l;
  s.lights = std::move(p.next);
  if (p.changed) s.radiance = s.sum_responses(s.lights);
  return p.result;
}

DcpResult Dcp::apply(const LightState& state) {
  const auto t0 = Clock::now();
  DcpResult r = commit(predict_change(state));
  r.seconds = seconds_since(t0);
  return r;
}

DcpResult Dcp::apply_lights(const Scene& lights) {
  const auto t0 = Clock::now();
  DcpResult r = commit(predict_state(lights, nullptr));
  r.seconds = seconds_since(t0);
  return r;
}

Snapshot Dcp::snapshot_of(const Prediction& p) const {
  return snapshot_of(p.next, p.changed ? s_->sum_responses(p.next, p.computed) : s_->radiance);
}

Snapshot Dcp::predict(const LightState& state) const {
  return snapshot_of(predict_change(state));
}

Snapshot Dcp::predict_lights(const Scene& lights) const {
  return snapshot_of(predict_state(lights, nullptr));
}

void Dcp::validate(const Scene& lights, const LightState& state) const {
  DcpResult unused;
  for (std::size_t i = 0; i < state.lights.size(); ++i) {
    const LightChange& c = state.lights[i];
    if (c.removed && !c.added) continue;  // gone: nothing left to judge
    const Light* l = lights.find_light(c.id);
    const std::string field = "lights[" + std::to_string(i) + "]";
    if (l == nullptr) throw DcpError(field + ".id", "no light '" + c.id + "'");
    if (c.added) {
      s_->check_added(*l, field, unused);
      continue;
    }
    // Only the fields the change sets: "on" alone needs no check.
    const dcp::LightChecks checks{c.position.has_value(), c.direction.has_value(),
                                  c.intensity.has_value() || c.color.has_value()};
    s_->check_light(*l, field, unused, checks);
  }
}

DcpResult Dcp::add_light(const Light& model) {
  if (model.id.empty()) throw DcpError("id", "DCP: a new light needs an id");
  if (s_->lights.find_light(model.id) != nullptr)
    throw DcpError("id", "DCP: light '" + model.id + "' already exists");
  LightChange add;
  add.id = model.id;
  add.added = model;
  return apply(LightState{{add}});
}

DcpResult Dcp::remove_light(const std::string& id) {
  if (s_->lights.find_light(id) == nullptr) throw DcpError("id", "DCP: no light '" + id + "'");
  LightChange remove;
  remove.id = id;
  remove.removed = true;
  return apply(LightState{{remove}});
}

Snapshot Dcp::snapshot() const {
  return snapshot_of(s_->lights, s_->radiance);
}

Snapshot Dcp::snapshot_of(const Scene& lights,
                          std::shared_ptr<const SnapshotFields> radiance) const {
  Rgb gain(1.0f);
  for (const Light& l : lights.lights) {
    const auto it = s_->scale_at_capture.find(l.id);
    if (it == s_->scale_at_capture.end()) continue;
    const Rgb now = dcp::state_scale(l);
    for (int c = 0; c < 3; ++c)
      if (it->second[c] > 0.0f) gain[c] = std::max(gain[c], now[c] / it->second[c]);
  }
  return Snapshot(s_->base, std::move(radiance), lights.lights, gain);
}
const std::vector<Light>& Dcp::lights() const {
  return s_->lights.lights;
}
const Scene& Dcp::lights_scene() const {
  return s_->lights;
}
const DcpPrecomputeReport& Dcp::precompute_report() const {
  return s_->report;
}
std::span<const UPoint> Dcp::upoints() const {
  return s_->upoints;
}
std::span<const Rgb> Dcp::albedo() const {
  return s_->albedo;
}

}  // namespace tilf::ilf
