#include <tilf/ilf/dcp.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

#include <tbb/parallel_for.h>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <map>

namespace tilf::ilf {
namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string format_point(const Vec3& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.3g, %.3g, %.3g)", p.x, p.y, p.z);
  return buf;
}

Rgb state_scale(const Light& l) {
  return l.on ? l.intensity * l.color : Rgb(0.0f);
}

bool same_geometry(const Light& a, const Light& b) {
  return a.position == b.position && a.direction == b.direction && a.tangent == b.tangent &&
         a.type == b.type && a.radius == b.radius && a.cone_angle == b.cone_angle &&
         a.falloff == b.falloff && a.width == b.width && a.height == b.height &&
         a.two_sided == b.two_sided && a.emission == b.emission;
}

bool same_scale(const Light& a, const Light& b) {
  return a.intensity == b.intensity && a.color == b.color && a.on == b.on;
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
  Scene lights;                             // current models, with their state
  std::vector<std::vector<Rgb>> responses;  // per light, at unit state
  std::shared_ptr<SnapshotBase> base;
  std::shared_ptr<const std::vector<Rgb>> radiance;
  DcpPrecomputeReport report;
  std::map<std::string, Rgb> captured_scale;  // state at capture, per light id

  std::vector<Rgb> response(const Light& light, std::uint64_t index, DirectStats* stats,
                            int* bounces) const {
    const std::vector<Rgb> e = direct_irradiance(light, upoints, *room, options.light_samples,
                                                 Rng::mix(options.seed ^ index), stats);
    std::vector<Rgb> out;
    const int b = solve_radiance(g, &clusters, albedo, e, options.solve, out);
    if (bounces != nullptr) *bounces = std::max(*bounces, b);
    return out;
  }

  // Σ state × response at every blur level (level-major: level · N + k).
  std::shared_ptr<const std::vector<Rgb>> sum_responses() const {
    const std::size_t n = upoints.size();
    std::vector<Rgb> sharp(n, Rgb(0.0f));
    for (std::size_t l = 0; l < responses.size(); ++l) {
      const Rgb s = state_scale(lights.lights[l]);
      if (s == Rgb(0.0f)) continue;
      for (std::size_t k = 0; k < n; ++k)
        sharp[k] += s * responses[l][k];
    }
    auto out = std::make_shared<std::vector<Rgb>>(n * (blurs.size() + 1), Rgb(0.0f));
    std::copy(sharp.begin(), sharp.end(), out->begin());
    for (std::size_t b = 0; b < blurs.size(); ++b) {
      Rgb* level = out->data() + (b + 1) * n;
      for (std::size_t j = 0; j < n; ++j)
        for (const auto& [k, w] : blurs[b][j])
          level[j] += w * sharp[k];
    }
    return out;
  }

  using Blur = std::vector<std::vector<std::pair<std::uint32_t, float>>>;
  std::vector<Blur> blurs;  // levels 1.. (level 0 is the sharp radiance)

  // Gaussian blur over each patch's same-surface neighbours, weights normalised.
  Blur make_blur(float sigma) const {
    Blur b(upoints.size());
    const auto near = upoint_neighbours(upoints, 2.5f * sigma);
    for (std::size_t j = 0; j < upoints.size(); ++j) {
      float sum = 0.0f;
      for (const std::uint32_t k : near[j]) {
        const Vec3 d = upoints[k].position - upoints[j].position;
        const float w = std::exp(-0.5f * glm::dot(d, d) / (sigma * sigma));
        b[j].emplace_back(k, w);
        sum += w;
      }
      for (auto& [k, w] : b[j])
        w /= sum;
    }
    return b;
  }

  // The capture is a blurred view of the room: an entry's value comes from probe pixels whose
  // footprint on the wall grows with the distance and the obliquity of the view (decimetres
  // on a far wall). A new capture is blurred the same way, so each entry compares the model
  // through a blur of its own: footprint = c · (distance + region size / 4) / √cos, in blur
  // levels of one UPoint spacing each, with c fitted so that the captured state's model
  // matches the captured table best.
  void fit_entry_blur(const Ilf& ilf) {
    const float spacing = std::sqrt(upoints.front().area);
    for (int level = 1; level < kBlurLevels; ++level)
      blurs.push_back(make_blur(static_cast<float>(level) * spacing));
    SnapshotBase& b = *base;
    b.upoint_count = upoints.size();
    b.levels = kBlurLevels;
    const std::shared_ptr<const std::vector<Rgb>> then = sum_responses();
    const std::size_t entries = b.links.weight.size();
    std::vector<float> footprint(entries, 0.0f);
    const float reach = 0.25f * glm::length(ilf.layout.region.extent());
    for (std::size_t e = 0; e < entries; ++e) {
      if (!(b.links.weight[e][0] > 0.0f)) continue;
      footprint[e] =
          (b.links.distance[e] + reach) / std::sqrt(std::max(b.links.cosine[e], 0.2f)) / spacing;
    }
    double best = INFINITY;
    float best_c = 0.0f;
    std::vector<float> level(entries, 0.0f);
    for (const float c : {0.0f, 0.02f, 0.04f, 0.06f, 0.09f, 0.13f, 0.18f}) {
      for (std::size_t e = 0; e < entries; ++e)
        level[e] = std::min(c * footprint[e], static_cast<float>(kBlurLevels - 1));
      double err = 0.0;
      for (std::size_t e = 0; e < entries; e += 3) {
        if (ilf.hits[e].kind != HitKind::Wall) continue;
        const float d = luminance(b.interpolate(*then, e, level[e]) - ilf.table[e]);
        err += static_cast<double>(d) * d;
      }
      if (err < best) best = err, best_c = c;
    }
    for (std::size_t e = 0; e < entries; ++e)
      level[e] = std::min(best_c * footprint[e], static_cast<float>(kBlurLevels - 1));
    b.level = std::move(level);
    report.blur_factor = best_c;
  }
  static constexpr int kBlurLevels = 5;

  // Lights must be finite, inside the room and not inside a solid; one touching a surface is
  // accepted (the closed forms are regularised) with a warning.
  void check_light(const Light& l, const std::string& field, DcpResult& result) const {
    const std::string name = "light '" + l.id + "'";
    if (!is_finite(l.position))
      throw DcpError(field + ".position", name + ": position is not finite");
    if (!is_finite(l.direction) || !(glm::length(l.direction) > 0.5f))
      throw DcpError(field + ".direction", name + ": direction is not a finite unit vector");
    if (!is_finite(l.emission) || !std::isfinite(l.intensity) || !is_finite(l.color) ||
        l.intensity < 0.0f || glm::any(glm::lessThan(l.color, Rgb(0.0f))) ||
        glm::any(glm::lessThan(l.emission, Rgb(0.0f)))) {
      throw DcpError(field + ".intensity",
                     name + ": emission, intensity and colour must be finite and >= 0");
    }
    if (!room_bounds.contains(l.position)) {
      throw DcpError(field + ".position",
                     name + ": position " + format_point(l.position) + " is outside the room " +
                         format_point(room_bounds.lo) + " - " + format_point(room_bounds.hi));
    }
    // Inside a solid: most axis rays leave through back faces.
    static constexpr std::array<Vec3, 6> axes = {Vec3(1, 0, 0),  Vec3(-1, 0, 0), Vec3(0, 1, 0),
                                                 Vec3(0, -1, 0), Vec3(0, 0, 1),  Vec3(0, 0, -1)};
    int inside = 0;
    float nearest = INFINITY;
    std::string nearest_surface;
    for (const Vec3& d : axes) {
      const auto hit = room->intersect(Ray{l.position, d, 0.0f, INFINITY});
      if (!hit) continue;
      if (glm::dot(hit->ng, d) > 0.0f) ++inside;
      if (hit->t < nearest) {
        nearest = hit->t;
        nearest_surface = room->scene().surfaces[hit->surface].name;
      }
    }
    if (inside >= 4) {
      throw DcpError(field + ".position", name + ": position " + format_point(l.position) +
                                              " is inside a solid (surface '" + nearest_surface +
                                              "')");
    }
    const float size = l.type == LightType::Rect ? 0.5f * std::hypot(l.width, l.height) : l.radius;
    if (nearest < size) {
      char buf[160];
      std::snprintf(buf, sizeof buf, "%.3g m from surface '%s', closer than its size %.3g m",
                    nearest, nearest_surface.c_str(), size);
      result.warnings.push_back(name + ": " + buf +
                                "; its irradiance there is clamped to that of the emitter's own "
                                "size");
    }
  }
};

Dcp::Dcp(std::shared_ptr<const Ilf> ilf, const Scene& room, const LightState& captured,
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

  // The models under the captured state: fitted emission = base × intensity × colour.
  s.lights.name = "dcp lights";
  s.lights.lights = ilf->lights;
  for (Light& l : s.lights.lights) {
    l.intensity = 1.0f;
    l.color = Rgb(1.0f);
    l.on = true;
  }
  LightState known;
  for (const LightChange& c : captured.lights) {
    if (s.lights.find_light(c.id) != nullptr) known.lights.push_back(c);
  }
  for (LightChange& c : known.lights)
    c.position.reset(), c.direction.reset();  // the models' measured geometry stands
  apply_light_state(s.lights, known);
  for (Light& l : s.lights.lights) {
    const Rgb scale = state_scale(l);
    const Light* declared = room.find_light(l.id);
    for (int c = 0; c < 3; ++c) {
      if (scale[c] > 1e-6f) {
        l.emission[c] /= scale[c];
      } else if (declared != nullptr) {
        l.emission[c] = declared->emission[c];  // unobservable channel: the scene's value
      }
    }
  }

  s.upoints = sample_upoints(s.room->scene(), options.upoints, options.seed);
  const std::size_t n = s.upoints.size();
  s.base = std::make_shared<SnapshotBase>();
  s.base->ilf = ilf;
  s.base->links = link_entries(ilf->layout, *s.room, s.upoints);
  const UPointObservation obs = observe_upoints(*ilf, s.base->links, n);
  s.observed = obs.radiance;
  s.g = FormFactors(s.upoints, *s.room, options.form_factor_samples, options.seed);
  s.clusters = Clusters(s.upoints, s.g, options.cluster_size, options.seed);
  s.report.clusters = s.clusters.size();
  s.report.rays = s.g.rays() + ilf->layout.entry_count;

  // Direct irradiance of each light under the captured state.
  std::vector<std::vector<Rgb>> direct;
  for (std::size_t l = 0; l < s.lights.lights.size(); ++l) {
    DirectStats st;
    direct.push_back(direct_irradiance(s.lights.lights[l], s.upoints, *s.room,
                                       options.light_samples, Rng::mix(options.seed ^ l), &st));
    s.report.rays += st.rays;
  }
  std::vector<Rgb> e_direct(n, Rgb(0.0f));
  for (std::size_t l = 0; l < direct.size(); ++l) {
    const Rgb sc = state_scale(s.lights.lights[l]);
    for (std::size_t k = 0; k < n; ++k)
      e_direct[k] += sc * direct[l][k];
  }

  // Albedo from the capture, twice: the second pass fills the unobserved patches' radiance in
  // the indirect irradiance with the first pass's model prediction. Each patch's ratio
  // π·L0/E0 is smoothed over its neighbourhood, weighted by E0: where the model's irradiance
  // is small (just outside a spot's cone) the capture's blur of the lit pool makes the ratio
  // meaningless, while brightly lit patches measure it well. Texture finer than the
  // neighbourhood stays in the table and is kept by the propagation (see Snapshot::entry).
  std::vector<char> seen(n, 0);
  for (std::size_t k = 0; k < n; ++k)
    seen[k] = obs.weight[k] >= 1.0f ? 1 : 0;
  std::vector<Rgb> fill = s.observed;
  for (std::size_t k = 0; k < n; ++k)
    if (!seen[k]) fill[k] = Rgb(0.0f);
  const float radius = options.albedo_radius * std::sqrt(s.upoints.front().area);
  const auto neighbours = upoint_neighbours(s.upoints, radius);
  s.albedo.assign(n, Rgb(0.0f));
  std::vector<Rgb> model;
  for (int pass = 0; pass < 2; ++pass) {
    std::vector<Rgb> ratio(n, Rgb(0.0f));
    std::vector<float> weight(n, 0.0f);
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t j) {
      if (!seen[j]) return;
      const float* row = s.g.row(j);
      Rgb e = e_direct[j];
      for (std::size_t k = 0; k < n; ++k)
        e += row[k] * fill[k];
      if (!(luminance(e) > 1e-12f) || !is_finite(e)) return;
      for (int c = 0; c < 3; ++c)
        ratio[j][c] = e[c] > 0.0f ? kPi * s.observed[j][c] / e[c] : 0.0f;
      weight[j] = luminance(e) * luminance(e);  // relative noise of the ratio falls with E
    });
    std::vector<char> reliable(n, 0);
    for (std::size_t j = 0; j < n; ++j) {
      Rgb sum(0.0f);
      float wsum = 0.0f;
      for (const std::uint32_t k : neighbours[j]) {
        const Vec3 d = s.upoints[k].position - s.upoints[j].position;
        const float q = 1.0f - glm::dot(d, d) / (radius * radius);
        const float w = weight[k] * q * q;
        sum += w * ratio[k];
        wsum += w;
      }
      if (wsum > 0.0f) {
        s.albedo[j] = glm::clamp(sum / wsum, Rgb(0.0f), Rgb(0.95f));
        reliable[j] = 1;
      }
    }
    // Patches with no lit, observed neighbour borrow their surface's weighted mean.
    std::map<int, std::pair<Rgb, float>> per_surface;
    for (std::size_t j = 0; j < n; ++j) {
      auto& [sum, w] = per_surface[s.upoints[j].surface];
      sum += weight[j] * ratio[j];
      w += weight[j];
    }
    s.report.borrowed = 0;
    for (std::size_t j = 0; j < n; ++j) {
      if (reliable[j]) continue;
      ++s.report.borrowed;
      const auto& [sum, w] = per_surface[s.upoints[j].surface];
      s.albedo[j] = w > 0.0f ? glm::clamp(sum / w, Rgb(0.0f), Rgb(0.95f)) : Rgb(0.5f);
    }
    if (pass == 0) {
      s.report.bounces = solve_radiance(s.g, &s.clusters, s.albedo, e_direct, options.solve, model);
      for (std::size_t k = 0; k < n; ++k)
        if (!seen[k]) fill[k] = model[k];
    }
  }
  s.report.observed = static_cast<std::size_t>(std::count(seen.begin(), seen.end(), 1));

  // One response per light at unit state.
  for (std::size_t l = 0; l < s.lights.lights.size(); ++l) {
    std::vector<Rgb> r;
    s.report.bounces = std::max(
        s.report.bounces, solve_radiance(s.g, &s.clusters, s.albedo, direct[l], options.solve, r));
    s.responses.push_back(std::move(r));
  }
  s.fit_entry_blur(*ilf);
  s.radiance = s.sum_responses();
  s.base->captured = *s.radiance;
  for (const Light& l : s.lights.lights)
    s.captured_scale.emplace(l.id, state_scale(l));
  s.report.upoints = n;
  s.report.linked_entries = s.base->links.linked;
  s.report.seconds = seconds_since(t0);
}

Dcp::~Dcp() = default;

DcpResult Dcp::apply(const LightState& state) {
  const auto t0 = Clock::now();
  State& s = *s_;
  DcpResult result;
  Scene next = s.lights;
  apply_light_state(next, state);  // unknown ids and zero directions: SceneError, no change
  std::map<std::string, std::size_t> field_of;
  for (std::size_t i = 0; i < state.lights.size(); ++i)
    field_of.emplace(state.lights[i].id, i);

  std::vector<std::size_t> moved;
  for (std::size_t l = 0; l < next.lights.size(); ++l) {
    const Light& now = next.lights[l];
    const Light& before = s.lights.lights[l];
    const auto f = field_of.find(now.id);
    const std::string field = "lights[" + std::to_string(f != field_of.end() ? f->second : l) + "]";
    if (!same_geometry(now, before)) {
      s.check_light(now, field, result);
      moved.push_back(l);
    } else if (!same_scale(now, before)) {
      s.check_light(now, field, result);
      ++result.lights_rescaled;
    } else {
      ++result.lights_unchanged;
    }
  }
  // Everything is valid: compute, then commit.
  std::vector<std::vector<Rgb>> responses;
  for (const std::size_t l : moved) {
    DirectStats st;
    responses.push_back(s.response(next.lights[l], l, &st, &result.bounces));
    result.rays += st.rays;
    result.upoints_updated += st.lit;
    result.upoints_skipped += st.skipped;
  }
  for (std::size_t i = 0; i < moved.size(); ++i)
    s.responses[moved[i]] = std::move(responses[i]);
  result.lights_moved = moved.size();
  s.lights = std::move(next);
  if (!moved.empty() || result.lights_rescaled > 0) s.radiance = s.sum_responses();
  result.seconds = seconds_since(t0);
  return result;
}

DcpResult Dcp::add_light(const Light& model) {
  const auto t0 = Clock::now();
  State& s = *s_;
  DcpResult result;
  if (model.id.empty()) throw DcpError("id", "DCP: a new light needs an id");
  if (s.lights.find_light(model.id) != nullptr)
    throw DcpError("id", "DCP: light '" + model.id + "' already exists");
  if (!(model.radius > 0.0f) || !std::isfinite(model.radius))
    throw DcpError("radius", "light '" + model.id + "': radius must be > 0");
  s.check_light(model, "light", result);
  DirectStats st;
  std::vector<Rgb> r = s.response(model, s.responses.size(), &st, &result.bounces);
  result.rays = st.rays;
  result.upoints_updated = st.lit;
  result.upoints_skipped = st.skipped;
  s.lights.lights.push_back(model);
  s.responses.push_back(std::move(r));
  result.lights_added = 1;
  result.lights_unchanged = s.lights.lights.size() - 1;
  s.radiance = s.sum_responses();
  result.seconds = seconds_since(t0);
  return result;
}

DcpResult Dcp::remove_light(const std::string& id) {
  const auto t0 = Clock::now();
  State& s = *s_;
  DcpResult result;
  const auto it = std::find_if(s.lights.lights.begin(), s.lights.lights.end(),
                               [&](const Light& l) { return l.id == id; });
  if (it == s.lights.lights.end()) throw DcpError("id", "DCP: no light '" + id + "'");
  const auto index = static_cast<std::size_t>(it - s.lights.lights.begin());
  s.lights.lights.erase(it);
  s.responses.erase(s.responses.begin() + static_cast<std::ptrdiff_t>(index));
  result.lights_removed = 1;
  result.lights_unchanged = s.lights.lights.size();
  s.radiance = s.sum_responses();
  result.seconds = seconds_since(t0);
  return result;
}

Snapshot Dcp::snapshot() const {
  Rgb gain(1.0f);
  for (const Light& l : s_->lights.lights) {
    const auto it = s_->captured_scale.find(l.id);
    if (it == s_->captured_scale.end()) continue;
    const Rgb now = state_scale(l);
    for (int c = 0; c < 3; ++c)
      if (it->second[c] > 0.0f) gain[c] = std::max(gain[c], now[c] / it->second[c]);
  }
  return Snapshot(s_->base, s_->radiance, s_->lights.lights, gain);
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
std::span<const Rgb> Dcp::captured_radiance() const {
  return s_->observed;
}

}  // namespace tilf::ilf
