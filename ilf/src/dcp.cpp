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

// Per UPoint, Σ w·a(e) and Σ w·b(e) over the measured wall entries e linked to it with weight w,
// where terms(e, a, b) returns false to skip e. Summed over fixed chunks of entries added in chunk
// order: the same bits whatever the scheduling.
template <class Terms>
std::pair<std::vector<Rgb>, std::vector<Rgb>> sum_per_upoint(const Ilf& table,
                                                             const EntryLinks& links, std::size_t n,
                                                             const Terms& terms) {
  constexpr std::size_t kChunk = 1 << 16;
  const std::size_t chunks = (table.sample_count() + kChunk - 1) / kChunk;
  std::vector<std::vector<Rgb>> chunk_a(chunks), chunk_b(chunks);
  tbb::parallel_for(std::size_t{0}, chunks, [&](std::size_t c) {
    chunk_a[c].assign(n, Rgb(0.0f));
    chunk_b[c].assign(n, Rgb(0.0f));
    const std::size_t end = std::min(table.sample_count(), (c + 1) * kChunk);
    for (std::size_t e = c * kChunk; e < end; ++e) {
      if (!table.measured_sample(e) || !links.has_links(e)) continue;
      Rgb a, b;
      if (!terms(e, a, b)) continue;
      for (int q = 0; q < kLinks; ++q) {
        const float w = links.weight(e, q);
        if (!(w > 0.0f)) continue;
        chunk_a[c][links.upoint(e, q)] += w * a;
        chunk_b[c][links.upoint(e, q)] += w * b;
      }
    }
  });
  std::pair<std::vector<Rgb>, std::vector<Rgb>> out{std::vector<Rgb>(n, Rgb(0.0f)),
                                                    std::vector<Rgb>(n, Rgb(0.0f))};
  for (std::size_t c = 0; c < chunks; ++c) {
    for (std::size_t k = 0; k < n; ++k) {
      out.first[k] += chunk_a[c][k];
      out.second[k] += chunk_b[c][k];
    }
  }
  return out;
}

// The second and later bounces: the radiance total less the first bounce ρ·E/π of the
// direct irradiance E.
std::vector<Rgb> later_bounces(std::span<const Rgb> total, std::span<const Rgb> albedo,
                               std::span<const Rgb> direct) {
  std::vector<Rgb> out(total.size());
  for (std::size_t k = 0; k < total.size(); ++k)
    out[k] = glm::max(total[k] - albedo[k] * direct[k] * (1.0f / kPi), Rgb(0.0f));
  return out;
}

// Per-UPoint values averaged over each UPoint's neighbourhood with weights w·(1 − d²/r²)²;
// `reliable` is 0 where no neighbour weighs anything (value left 0).
struct Smoothed {
  std::vector<Rgb> value;
  std::vector<char> reliable;
};
Smoothed smooth(std::span<const UPoint> upoints,
                const std::vector<std::vector<std::uint32_t>>& neighbours, float radius,
                std::span<const Rgb> value, std::span<const float> weight) {
  Smoothed out{std::vector<Rgb>(upoints.size(), Rgb(0.0f)), std::vector<char>(upoints.size(), 0)};
  for (std::size_t j = 0; j < upoints.size(); ++j) {
    Rgb sum(0.0f);
    float wsum = 0.0f;
    for (const std::uint32_t k : neighbours[j]) {
      const Vec3 d = upoints[k].position - upoints[j].position;
      const float q = 1.0f - glm::dot(d, d) / (radius * radius);
      const float w = weight[k] * q * q;
      sum += w * value[k];
      wsum += w;
    }
    if (wsum > 0.0f) {
      out.value[j] = sum / wsum;
      out.reliable[j] = 1;
    }
  }
  return out;
}

// Per light, the factor on its fitted emission that makes its first bounce match the capture
// where it lights the walls, at the albedo the walls show around them where only later
// bounces light them: T ≈ ρ·(X_later + Σ_l s_l·X_l) per UPoint (sums over its entries),
// least squares over the channels of the UPoints that have that albedo and whose light is
// mostly first bounce, pulled gently towards 1. The capture alone cannot tell a dim lamp on a
// bright floor from a bright lamp on a dim one; the walls the lamp does not reach can, and a
// moved lamp lights floor of their albedo, not its old pool's. One factor per light: the
// lamp's colour is the model's, measured where the probes saw it. A light that lights no wall
// with such an albedo (a panel lighting every wall) keeps its emission.
std::vector<float> emission_scales(std::span<const Rgb> seen, std::span<const Rgb> later,
                                   std::span<const std::vector<Rgb>> first,
                                   const Smoothed& albedo) {
  const std::size_t lights = first.size();
  std::vector<double> a(lights * lights, 0.0), b(lights, 0.0);
  std::vector<Rgb> x(lights);
  for (std::size_t j = 0; j < seen.size(); ++j) {
    if (!albedo.reliable[j]) continue;
    Rgb direct(0.0f);
    for (std::size_t l = 0; l < lights; ++l)
      direct += first[l][j];
    if (!(luminance(direct) > luminance(later[j]))) continue;
    const Rgb rho = albedo.value[j];
    const Rgb residual = seen[j] - rho * later[j];
    for (std::size_t l = 0; l < lights; ++l)
      x[l] = rho * first[l][j];
    for (std::size_t l = 0; l < lights; ++l) {
      b[l] += glm::dot(Vec3(x[l]), Vec3(residual));
      for (std::size_t m = 0; m < lights; ++m)
        a[l * lights + m] += glm::dot(Vec3(x[l]), Vec3(x[m]));
    }
  }
  constexpr double kPull = 0.02;  // towards 1, relative to the light's own weight
  for (std::size_t l = 0; l < lights; ++l) {
    const double own = a[l * lights + l];
    if (!(own > 1e-30)) {  // the light lights nothing the capture measured: kept as it is
      for (std::size_t m = 0; m < lights; ++m)
        a[l * lights + m] = a[m * lights + l] = 0.0;
      a[l * lights + l] = 1.0, b[l] = 1.0;
      continue;
    }
    a[l * lights + l] += kPull * own, b[l] += kPull * own;
  }
  // Gauss-Seidel: the system is symmetric positive definite, small and nearly diagonal
  // (lights share few walls).
  std::vector<double> s(lights, 1.0);
  for (int sweep = 0; sweep < 100; ++sweep) {
    for (std::size_t l = 0; l < lights; ++l) {
      double v = b[l];
      for (std::size_t m = 0; m < lights; ++m)
        if (m != l) v -= a[l * lights + m] * s[m];
      s[l] = v / a[l * lights + l];
    }
  }
  std::vector<float> scale(lights);
  for (std::size_t l = 0; l < lights; ++l)
    scale[l] = std::isfinite(s[l]) ? static_cast<float>(std::clamp(s[l], 0.25, 4.0)) : 1.0f;
  return scale;
}

bool same_scale(const Light& a, const Light& b) {
  return a.intensity == b.intensity && a.color == b.color && a.on == b.on;
}

// Which aspects of a light Dcp::State::check_light checks.
struct LightChecks {
  bool position = true;   // finite, inside the room, not inside a solid
  bool direction = true;  // finite unit vector
  bool emission = true;   // emission, intensity and colour finite and >= 0
};

// The aspects a change from `before` to `now` touches (a geometry change other than position
// and direction, which light states cannot make, checks everything).
LightChecks changed_aspects(const Light& now, const Light& before) {
  LightChecks c;
  c.position = now.position != before.position;
  c.direction = now.direction != before.direction || now.tangent != before.tangent;
  c.emission = !same_scale(now, before) || now.emission != before.emission;
  Light rest = now;
  rest.position = before.position, rest.direction = before.direction;
  rest.tangent = before.tangent, rest.emission = before.emission;
  if (!same_geometry(rest, before)) c = {};
  return c;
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
  Scene lights;  // current models, with their state
  std::shared_ptr<const CaptureViews> views;
  std::vector<SnapshotFields> responses;  // per light, at unit state
  std::shared_ptr<SnapshotBase> base;
  std::shared_ptr<const SnapshotFields> radiance;
  DcpPrecomputeReport report;
  std::map<std::string, Rgb> captured_scale;  // state at capture, per light id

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
    out.pixels = views->gather(later_bounces(out.total, albedo, e));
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

  // Σ state × response, over the lights of `at` (the current ones, or a prediction's),
  // `replaced` standing in for the responses of the lights it names.
  std::shared_ptr<const SnapshotFields> sum_responses(
      const Scene& at, const std::map<std::size_t, const SnapshotFields*>& replaced = {}) const {
    auto out = std::make_shared<SnapshotFields>();
    out->total.assign(upoints.size(), Rgb(0.0f));
    out->pixels.assign(views->pixel_count(), Rgb(0.0f));
    for (std::size_t l = 0; l < responses.size(); ++l) {
      const Rgb sc = state_scale(at.lights[l]);
      if (sc == Rgb(0.0f)) continue;
      const auto it = replaced.find(l);
      const SnapshotFields& r = it != replaced.end() ? *it->second : responses[l];
      for (std::size_t k = 0; k < r.total.size(); ++k)
        out->total[k] += sc * r.total[k];
      for (std::size_t p = 0; p < r.pixels.size(); ++p)
        out->pixels[p] += sc * r.pixels[p];
    }
    return out;
  }

  // Lights must be finite, inside the room and not inside a solid; one touching a surface is
  // accepted (the closed forms are regularised) with a warning. Only the aspects in `checks`
  // are checked: a change is judged on what it changes, so that a stored value it leaves alone
  // (a fitted position, say) cannot make the light unchangeable.
  void check_light(const Light& l, const std::string& field, DcpResult& result,
                   LightChecks checks = {}) const {
    const std::string name = "light '" + l.id + "'";
    if (checks.direction && (!is_finite(l.direction) || !(glm::length(l.direction) > 0.5f)))
      throw DcpError(field + ".direction", name + ": direction is not a finite unit vector");
    if (checks.emission &&
        (!is_finite(l.emission) || !std::isfinite(l.intensity) || !is_finite(l.color) ||
         l.intensity < 0.0f || glm::any(glm::lessThan(l.color, Rgb(0.0f))) ||
         glm::any(glm::lessThan(l.emission, Rgb(0.0f))))) {
      throw DcpError(field + ".intensity",
                     name + ": emission, intensity and colour must be finite and >= 0");
    }
    if (!checks.position) return;
    if (!is_finite(l.position))
      throw DcpError(field + ".position", name + ": position is not finite");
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
  s.base->links = ilf->atlas != nullptr ? link_texels(*ilf->atlas, s.upoints)
                                        : link_entries(ilf->layout, *s.room, s.upoints);
  auto views = options.view_subsamples > 0 ? std::make_shared<CaptureViews>(
                                                 *ilf, *s.room, s.base->links,
                                                 options.view_subsamples, options.max_view_points)
                                           : std::make_shared<CaptureViews>();
  const UPointObservation obs = observe_upoints(*ilf, s.base->links, n, views->parallel_entries());
  s.observed = obs.radiance;
  s.g = FormFactors(s.upoints, *s.room, options.form_factor_samples, options.seed);
  s.clusters = Clusters(s.upoints, s.g, options.cluster_size, options.seed);
  s.report.clusters = s.clusters.size();
  s.report.rays = s.g.rays() + ilf->sample_count();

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
  // the indirect irradiance with the first pass's model prediction. The capture is compared
  // with the model as the capture saw it: each wall entry's value T is fitted as ρ·X, with X
  // the first bounce at unit albedo through the capture's views plus the indirect irradiance
  // (from the observed radiance of the other patches) over π, least squares per UPoint over
  // its linked entries. Reading X sharp instead would bias ρ low wherever the capture's blur
  // spreads a lit pool (by a quarter on simple-room's floor). The ratios are then smoothed
  // over a neighbourhood, weighted by ΣX²: brightly lit patches measure ρ well. Texture finer
  // than the neighbourhood stays in the table and is kept by the propagation (Snapshot::entry).
  std::vector<char> seen(n, 0);
  for (std::size_t k = 0; k < n; ++k)
    seen[k] = obs.weight[k] >= 1.0f ? 1 : 0;
  std::vector<Rgb> fill = s.observed;
  for (std::size_t k = 0; k < n; ++k)
    if (!seen[k]) fill[k] = Rgb(0.0f);
  const float radius = options.albedo_radius * std::sqrt(s.upoints.front().area);
  const auto neighbours = upoint_neighbours(s.upoints, radius);
  // Every light's first bounce under the captured state per probe pixel, at the views' current
  // albedo.
  const auto first_bounces = [&] {
    std::vector<std::vector<Rgb>> out;
    for (std::size_t l = 0; l < s.lights.lights.size(); ++l) {
      DirectStats st;
      out.push_back(views->first_bounce(s.lights.lights[l], *s.room, options.light_samples,
                                        Rng::mix(options.seed ^ l), &st));
      s.report.rays += st.rays;
      const Rgb sc = state_scale(s.lights.lights[l]);
      for (Rgb& v : out.back())
        v *= sc;
    }
    return out;
  };
  const auto add = [](std::vector<Rgb>& sum, const std::vector<Rgb>& term) {
    for (std::size_t k = 0; k < sum.size(); ++k)
      sum[k] += term[k];
  };
  std::vector<std::vector<Rgb>> first = first_bounces();  // E/π per light and probe pixel
  std::vector<Rgb> unit_pixels(views->pixel_count(), Rgb(0.0f));
  for (const std::vector<Rgb>& f : first)
    add(unit_pixels, f);
  const Ilf& table = *ilf;
  const EntryLinks& links = s.base->links;
  // Irradiance from the radiance `from` of the other patches.
  const auto irradiance = [&](const std::vector<Rgb>& from) {
    std::vector<Rgb> e_out(n, Rgb(0.0f));
    tbb::parallel_for(std::size_t{0}, n, [&](std::size_t j) {
      const FormFactors::Row row = s.g.row(j);
      Rgb e(0.0f);
      for (std::size_t k = 0; k < n; ++k)
        e += row[k] * from[k];
      e_out[j] = e;
    });
    return e_out;
  };
  // Per UPoint the least-squares ratio of Σ T·X over Σ X² and its weight, smoothed.
  constexpr float kMaxAlbedo = 0.95f;
  const auto smoothed_ratio = [&](const std::vector<Rgb>& tx, const std::vector<Rgb>& xx,
                                  std::vector<Rgb>* ratio, std::vector<float>* weight) {
    ratio->assign(n, Rgb(0.0f));
    weight->assign(n, 0.0f);
    for (std::size_t j = 0; j < n; ++j) {
      if (!seen[j] || !(luminance(xx[j]) > 1e-24f) || !is_finite(xx[j])) continue;
      for (int c = 0; c < 3; ++c)
        (*ratio)[j][c] = xx[j][c] > 0.0f ? tx[j][c] / xx[j][c] : 0.0f;
      (*weight)[j] = luminance(xx[j]);
    }
    Smoothed out = smooth(s.upoints, neighbours, radius, *ratio, *weight);
    for (Rgb& v : out.value)
      v = glm::clamp(v, Rgb(0.0f), Rgb(kMaxAlbedo));
    return out;
  };
  // The albedo fitted as T ≈ ρ·X over the entries for which `x_of(e, x)` gives an X.
  const auto fit_albedo = [&](const auto& x_of, std::vector<Rgb>* ratio,
                              std::vector<float>* weight) {
    const auto [tx, xx] = sum_per_upoint(table, links, n, [&](std::size_t e, Rgb& a, Rgb& b) {
      const Rgb t = table.sample(e);
      Rgb x(0.0f);
      if (!is_finite(t) || !x_of(e, x)) return false;
      a = t * x;
      b = x * x;
      return true;
    });
    return smoothed_ratio(tx, xx, ratio, weight);
  };

  // The fitted emission, calibrated against the albedo of the walls no light's first bounce
  // reaches (under a thousandth of its brightest pixel: a bound a wrong emission scale does
  // not move), with the other patches' irradiance `e_later` from `fill` after the first pass.
  s.report.emission_scale.assign(s.lights.lights.size(), 1.0f);
  const auto calibrate_emission = [&](const std::vector<Rgb>& e_later) {
    std::vector<float> dark(first.size(), 0.0f);
    for (std::size_t l = 0; l < first.size(); ++l) {
      for (const Rgb& v : first[l])
        dark[l] = std::max(dark[l], luminance(v));
      dark[l] *= 1e-3f;
    }
    const auto later_of = [&](std::size_t e) {
      return s.base->interpolate(e_later, e) * (1.0f / kPi);
    };
    std::vector<Rgb> ratio;
    std::vector<float> weight;
    const auto unlit_x = [&](std::size_t e, Rgb& x) {
      if (!views->viewed(e) || views->parallel(e)) return false;
      for (std::size_t l = 0; l < first.size(); ++l)
        if (luminance(views->blend(first[l], e)) > dark[l]) return false;
      x = later_of(e);
      return true;
    };
    const Smoothed rho = fit_albedo(unlit_x, &ratio, &weight);
    // Per UPoint over its viewed entries: Σ T and Σ X_later, then Σ X_l per light.
    const auto viewed_sum = [&](const auto& term_a, const auto& term_b) {
      return sum_per_upoint(table, links, n, [&](std::size_t e, Rgb& a, Rgb& b) {
        if (!is_finite(table.sample(e)) || !views->viewed(e) || views->parallel(e)) return false;
        a = term_a(e);
        b = term_b(e);
        return true;
      });
    };
    const auto [seen_sum, later_sum] =
        viewed_sum([&](std::size_t e) { return table.sample(e); }, later_of);
    std::vector<std::vector<Rgb>> first_sum;
    for (const std::vector<Rgb>& f : first)
      first_sum.push_back(viewed_sum([&](std::size_t e) { return views->blend(f, e); },
                                     [](std::size_t) { return Rgb(0.0f); })
                              .first);
    s.report.emission_scale = emission_scales(seen_sum, later_sum, first_sum, rho);
    std::fill(unit_pixels.begin(), unit_pixels.end(), Rgb(0.0f));
    std::fill(e_direct.begin(), e_direct.end(), Rgb(0.0f));
    for (std::size_t l = 0; l < first.size(); ++l) {
      const float k = s.report.emission_scale[l];
      s.lights.lights[l].emission *= k;
      for (Rgb& v : first[l])
        v *= k;
      add(unit_pixels, first[l]);
      const Rgb sc = k * state_scale(s.lights.lights[l]);
      for (std::size_t j = 0; j < n; ++j)
        e_direct[j] += sc * direct[l][j];
    }
  };

  s.albedo.assign(n, Rgb(0.0f));
  std::vector<Rgb> model;
  std::vector<Rgb> e_indirect = irradiance(fill);
  for (int pass = 0; pass < 2; ++pass) {
    const auto captured_x = [&](std::size_t e, Rgb& x) {
      if (views->parallel(e)) return false;
      x = s.base->interpolate(e_indirect, e);
      if (views->viewed(e)) {
        x = x * (1.0f / kPi) + views->blend(unit_pixels, e);
      } else {
        x = (x + s.base->interpolate(e_direct, e)) * (1.0f / kPi);
      }
      return true;
    };
    std::vector<Rgb> ratio;
    std::vector<float> weight;
    const Smoothed fitted = fit_albedo(captured_x, &ratio, &weight);
    s.albedo = fitted.value;
    // Patches with no lit, observed neighbour borrow their surface's weighted mean.
    std::map<int, std::pair<Rgb, float>> per_surface;
    for (std::size_t j = 0; j < n; ++j) {
      auto& [sum, w] = per_surface[s.upoints[j].surface];
      sum += weight[j] * ratio[j];
      w += weight[j];
    }
    s.report.borrowed = 0;
    for (std::size_t j = 0; j < n; ++j) {
      if (fitted.reliable[j]) continue;
      ++s.report.borrowed;
      const auto& [sum, w] = per_surface[s.upoints[j].surface];
      s.albedo[j] = w > 0.0f ? glm::clamp(sum / w, Rgb(0.0f), Rgb(kMaxAlbedo)) : Rgb(0.5f);
    }
    if (pass == 0) {
      s.report.bounces = solve_radiance(s.g, &s.clusters, s.albedo, e_direct, options.solve, model);
      for (std::size_t k = 0; k < n; ++k)
        if (!seen[k]) fill[k] = model[k];
      e_indirect = irradiance(fill);
      if (options.calibrate_emission && !views->empty() && !first.empty())
        calibrate_emission(e_indirect);
    }
  }
  s.report.observed = static_cast<std::size_t>(std::count(seen.begin(), seen.end(), 1));

  // Rounds against the capture's blur of the later bounces. The capture blurs every bounce,
  // across surfaces too (a pixel at a dark wall's edge also sees the bright ceiling), and that
  // blur inflates the observed radiance gathered above (by 13 % on simple-room's ceiling and
  // walls), while the fit reads the later bounces sharp. Each round reads the whole model,
  // every bounce at the current albedo, through the capture's views and scales the albedo by
  // what the capture saw over what the model predicts, per UPoint, smoothed as above.
  for (int round = 0; round < options.albedo_rounds && !views->empty(); ++round) {
    views->set_albedo(s.upoints, s.albedo);
    solve_radiance(s.g, &s.clusters, s.albedo, e_direct, options.solve, model);
    std::vector<Rgb> pixels = views->gather(later_bounces(model, s.albedo, e_direct));
    for (const std::vector<Rgb>& f : first_bounces())
      add(pixels, f);
    const auto [seen_sum, model_sum] =
        sum_per_upoint(table, links, n, [&](std::size_t e, Rgb& a, Rgb& b) {
          a = table.sample(e);
          b = views->viewed(e) ? views->blend(pixels, e) : s.base->interpolate(model, e);
          return is_finite(a) && is_finite(b) && !views->parallel(e);
        });
    std::vector<Rgb> scaled = s.albedo;
    for (std::size_t j = 0; j < n; ++j) {
      Rgb sum(0.0f), wsum(0.0f);
      for (const std::uint32_t k : neighbours[j]) {
        if (!seen[k]) continue;
        const Vec3 d = s.upoints[k].position - s.upoints[j].position;
        const float q = 1.0f - glm::dot(d, d) / (radius * radius);
        sum += q * q * seen_sum[k];
        wsum += q * q * model_sum[k];
      }
      for (int c = 0; c < 3; ++c) {
        if (wsum[c] > 1e-20f && std::isfinite(sum[c] / wsum[c]))
          scaled[j][c] = std::clamp(s.albedo[j][c] * sum[c] / wsum[c], 0.0f, kMaxAlbedo);
      }
    }
    s.albedo = std::move(scaled);
  }

  // One response per light at unit state.
  views->set_albedo(s.upoints, s.albedo);
  s.views = views;
  s.base->views = views;
  for (std::size_t l = 0; l < s.lights.lights.size(); ++l) {
    DcpResult r;
    s.responses.push_back(s.response(s.lights.lights[l], l, &r));
    s.report.bounces = std::max(s.report.bounces, r.bounces);
    s.report.rays += r.rays;
  }
  s.radiance = s.sum_responses(s.lights);
  s.base->captured = *s.radiance;
  for (const Light& l : s.lights.lights)
    s.captured_scale.emplace(l.id, state_scale(l));
  s.report.view_pixels = views->pixel_count();
  s.report.view_points = views->wall_points();
  s.report.view_subsamples = views->empty() ? 0 : views->subsamples();
  s.report.viewed_entries = views->viewed_entries();
  s.report.own_view_entries = views->own_view_entries();
  s.report.parallel_entries = static_cast<std::size_t>(
      std::count(views->parallel_entries().begin(), views->parallel_entries().end(), 1));
  s.report.upoints = n;
  s.report.linked_entries = s.base->links.linked;
  s.report.seconds = seconds_since(t0);
}

Dcp::~Dcp() = default;

// What applying `state` gives, without changing anything: the validated lights after it, and
// the responses of the lights it moves (rescaled lights keep theirs).
struct Dcp::Prediction {
  Scene next;
  std::map<std::size_t, SnapshotFields> moved;
  DcpResult result;
};

Dcp::Prediction Dcp::predict_state(const LightState& state) const {
  const State& s = *s_;
  Prediction p;
  p.next = s.lights;
  apply_light_state(p.next, state);  // unknown ids and zero directions: SceneError, no change
  std::map<std::string, std::size_t> field_of;
  for (std::size_t i = 0; i < state.lights.size(); ++i)
    field_of.emplace(state.lights[i].id, i);
  std::vector<std::size_t> moved;
  for (std::size_t l = 0; l < p.next.lights.size(); ++l) {
    const Light& now = p.next.lights[l];
    const Light& before = s.lights.lights[l];
    const auto f = field_of.find(now.id);
    const std::string field = "lights[" + std::to_string(f != field_of.end() ? f->second : l) + "]";
    if (!same_geometry(now, before)) {
      s.check_light(now, field, p.result, changed_aspects(now, before));
      moved.push_back(l);
    } else if (!same_scale(now, before)) {
      s.check_light(now, field, p.result, changed_aspects(now, before));
      ++p.result.lights_rescaled;
    } else {
      ++p.result.lights_unchanged;
    }
  }
  for (const std::size_t l : moved)  // everything is valid: compute
    p.moved.emplace(l, s.response(p.next.lights[l], l, &p.result));
  p.result.lights_moved = moved.size();
  return p;
}

DcpResult Dcp::apply(const LightState& state) {
  const auto t0 = Clock::now();
  State& s = *s_;
  Prediction p = predict_state(state);
  for (auto& [l, response] : p.moved)  // commit
    s.responses[l] = std::move(response);
  const bool changed = !p.moved.empty() || p.result.lights_rescaled > 0;
  s.lights = std::move(p.next);
  if (changed) s.radiance = s.sum_responses(s.lights);
  p.result.seconds = seconds_since(t0);
  return p.result;
}

Snapshot Dcp::predict(const LightState& state) const {
  const Prediction p = predict_state(state);
  std::map<std::size_t, const SnapshotFields*> replaced;
  for (const auto& [l, response] : p.moved)
    replaced.emplace(l, &response);
  const bool changed = !p.moved.empty() || p.result.lights_rescaled > 0;
  return snapshot_of(p.next, changed ? s_->sum_responses(p.next, replaced) : s_->radiance);
}

void Dcp::validate(const Scene& lights, const LightState& state) const {
  DcpResult unused;
  for (std::size_t i = 0; i < state.lights.size(); ++i) {
    const LightChange& c = state.lights[i];
    const Light* l = lights.find_light(c.id);
    if (l == nullptr)
      throw DcpError("lights[" + std::to_string(i) + "].id", "no light '" + c.id + "'");
    // Only the fields the change sets: "on" alone needs no check.
    const LightChecks checks{c.position.has_value(), c.direction.has_value(),
                             c.intensity.has_value() || c.color.has_value()};
    s_->check_light(*l, "lights[" + std::to_string(i) + "]", unused, checks);
  }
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
  SnapshotFields r = s.response(model, s.responses.size(), &result);
  s.lights.lights.push_back(model);
  s.responses.push_back(std::move(r));
  result.lights_added = 1;
  result.lights_unchanged = s.lights.lights.size() - 1;
  s.radiance = s.sum_responses(s.lights);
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
  s.radiance = s.sum_responses(s.lights);
  result.seconds = seconds_since(t0);
  return result;
}

Snapshot Dcp::snapshot() const {
  return snapshot_of(s_->lights, s_->radiance);
}

Snapshot Dcp::snapshot_of(const Scene& lights,
                          std::shared_ptr<const SnapshotFields> radiance) const {
  Rgb gain(1.0f);
  for (const Light& l : lights.lights) {
    const auto it = s_->captured_scale.find(l.id);
    if (it == s_->captured_scale.end()) continue;
    const Rgb now = state_scale(l);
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
