#pragma once
// Dynamic Change Propagation (docs/dcp.md): predicts the ILF a new capture would record after
// the room's lights move, dim, change colour, switch, appear or disappear, from the static
// capture alone.
//
// Once: UPoints over the room, their captured radiance from the ILF entries that see them,
// albedo ρ = π·L0 / E0 with E0 = direct irradiance of the captured state + irradiance from the
// *observed* radiance of the other patches, each model's emission calibrated against the
// walls its first bounce lights (a fitted lamp's flux error would otherwise hide in the
// albedo of its pool and mispredict wherever it moves), form factors, the capture's views
// replayed (capture_views.hpp), and one response per light (the multi-bounce radiance it alone
// produces at unit state, its first bounce also per probe pixel). Per change: a light whose
// geometry moved gets its direct term and response recomputed; intensity, colour and on/off
// only reweight the responses (no rays); untouched lights cost nothing.
#include <tilf/ilf/snapshot.hpp>
#include <tilf/ilf/transport.hpp>
#include <tilf/render/light_state.hpp>
#include <tilf/render/progress.hpp>

#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace tilf::ilf {

struct DcpOptions {
  int upoints = 4096;
  int light_samples = 1;        // shadow rays per UPoint and light (1: to the emitter's centre)
  int form_factor_samples = 1;  // visibility rays per UPoint pair
  int cluster_size = 16;        // UPoints per cluster for the second and later bounces
  SolveOptions solve;
  float albedo_radius = 12.0f;  // albedo smoothing radius, in UPoint spacings
  // Rounds that refit the albedo with every bounce read through the capture's views (0: the
  // later bounces read sharp, gathered from the observed radiance, which the capture's blur
  // inflates). Measurements: docs/dcp.md.
  int albedo_rounds = 2;
  // Scale each light model's emission so that its first bounce matches the capture where it
  // lights the walls, at the albedo of the walls it does not light (the scale is in
  // DcpPrecomputeReport::emission_scale and in lights()). A light keeps its emission where no
  // wall it lights lies near walls that no light reaches (the studio's panels light every wall
  // but the ceiling). Measurements: docs/dcp.md.
  bool calibrate_emission = true;
  // Wall points per probe pixel side for the capture's views (capture_views.hpp), fewer where
  // the capture has so many pixels that they would exceed max_view_points; 0: no views,
  // entries read the UPoints' model unblurred. More points follow a pool's edge through wide
  // pixels better and cost time and memory (docs/dcp.md).
  int view_subsamples = 8;
  std::size_t max_view_points = std::size_t{5} << 19;  // 2.6 M: 4 per side at 6x2x6 64x32
  std::uint64_t seed = 1;
  Progress* progress = nullptr;  // if set: the precompute's stages expected and counted
};

// A rejected light or state; field() is the JSON path of the offending value.
class DcpError : public std::runtime_error {
 public:
  DcpError(std::string field, const std::string& message)
      : std::runtime_error(message), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

struct DcpPrecomputeReport {
  double seconds = 0.0;
  std::size_t upoints = 0, observed = 0, borrowed = 0;  // borrowed: albedo from neighbours
  std::size_t linked_entries = 0;
  std::size_t clusters = 0;
  std::uint64_t rays = 0;
  int bounces = 0;
  std::size_t view_pixels = 0, view_points = 0;  // probe pixels replayed, their wall points
  int view_subsamples = 0;                       // wall points per pixel side used
  std::size_t viewed_entries = 0;                // entries read through the capture's views
  std::size_t unseen_entries = 0;     // of those, whose wall point no probe saw (along the line)
  std::size_t own_view_entries = 0;   // texels no probe saw, masked_entries: at their own point
  std::size_t masked_entries = 0;     // seen only through masked pixels
  std::vector<float> emission_scale;  // per light: the calibration of its emission
};

// What one change cost and what it skipped.
struct DcpResult {
  double seconds = 0.0;
  std::size_t lights_unchanged = 0;  // cost nothing
  std::size_t lights_rescaled = 0;   // intensity / colour / on: a weighted sum, no rays
  std::size_t lights_moved = 0;      // position / direction: direct term and response redone
  std::size_t lights_added = 0, lights_removed = 0;
  std::uint64_t rays = 0;
  std::size_t upoints_updated = 0;      // UPoints whose direct light was recomputed
  std::size_t upoints_skipped = 0;      // UPoints a moved light cannot reach: no shadow rays
  std::size_t view_pixels_updated = 0;  // probe pixels the moved light reaches (capture views)
  std::size_t view_pixels_skipped = 0;
  int bounces = 0;
  std::vector<std::string> warnings;  // e.g. a lamp touching a wall
};

class Dcp {
 public:
  // ilf: the static capture with its light models; room: its surfaces (the scene's own lights
  // are not used); capture_state: the light state the probes were taken under, so that the models'
  // fitted emission is read as that state's (intensity, colour) times a base emission.
  Dcp(std::shared_ptr<const Ilf> ilf, const Scene& room, const LightState& capture_state,
      const DcpOptions& options = {});
  ~Dcp();
  Dcp(const Dcp&) = delete;
  Dcp& operator=(const Dcp&) = delete;

  // Applies a light state (ids must be the models'; see lights_scene() for parsing JSON), its
  // additions and removals included. Validated as a whole first: on a DcpError or SceneError
  // nothing changes. The lights the DCP holds responses for only grow: a removed light keeps
  // its response (a removal is a sum), so that a light present again with the same geometry
  // (a past version predicted) costs no rays; a new light costs its response.
  DcpResult apply(const LightState& state);
  // Makes the present lights exactly `lights` (a scene holding light models only, such as
  // lights_scene() after changes): each compared by id with what the DCP holds, at the same
  // cost as the change between them.
  DcpResult apply_lights(const Scene& lights);
  // Checks, without changing anything, that the lights of `lights` that `state` mentions could
  // be applied (inside the room, not inside a solid, finite), on the fields state sets only (a
  // stored value it leaves alone is not judged again): throws DcpError naming
  // "lights[i].<field>" by the index in state. Safe to call while another thread applies.
  void validate(const Scene& lights, const LightState& state) const;
  // A light that the capture did not contain, with its absolute emission and state; apply()
  // with that addition (or removal).
  DcpResult add_light(const Light& model);
  DcpResult remove_light(const std::string& id);

  Snapshot snapshot() const;
  // The snapshot apply(state) would give, without changing anything (safe beside other
  // readers; apply() must not run at the same time). Throws as apply() does.
  Snapshot predict(const LightState& state) const;
  // The snapshot of exactly these lights (apply_lights without changing anything): a past
  // version's lights, whatever lights the DCP holds now.
  Snapshot predict_lights(const Scene& lights) const;
  const std::vector<Light>& lights() const;  // present
  // A scene holding only the present light models: what parse_light_state validates against.
  const Scene& lights_scene() const;

  const DcpPrecomputeReport& precompute_report() const;
  std::span<const UPoint> upoints() const;
  std::span<const Rgb> albedo() const;

 private:
  struct State;
  struct Prediction;
  // state, if given: the change that led to `next`, whose indices errors name.
  Prediction predict_state(Scene next, const LightState* state) const;
  Prediction predict_change(const LightState& state) const;
  DcpResult commit(Prediction p);
  Snapshot snapshot_of(const Prediction& p) const;
  Snapshot snapshot_of(const Scene& lights, std::shared_ptr<const SnapshotFields> radiance) const;
  std::unique_ptr<State> s_;
};

}  // namespace tilf::ilf
