#pragma once
// The service's temporal ILF (DESIGN.md §1, §5.5): the typed core (ilf/temporal_ilf.hpp)
// between the durable timeline (timeline.hpp) and a DCP worker that applies changes in timeline
// order as they arrive. On a shared timeline (replicas on one PostgreSQL) the events other
// replicas append are followed as they are announced, and every event, this process's own
// included, enters in the store's order; a post first reads what the others stored, so that it
// is validated against it.
//
// post() validates a typed change as a whole against the lights as accepted so far, appends it
// to the timeline (durable before it returns) and wakes the worker. The accepted lights move
// only once an event is on disk; a failed commit refuses its change and the timeline retries on
// the next; a change to the values the lights already have takes no event. The worker takes
// every event that arrived since its last run, composes them (a burst costs one DCP run; the
// others are counted as coalesced) and publishes a snapshot version = the last event id it
// applied. Readers get snapshots of any time t: the latest event at or before t; versions the
// worker coalesced away, or evicted from the cache, are predicted on demand (the worker's DCP
// is never rewound). Times are ns since the Unix epoch and never decrease along the timeline.
#include <tilf/ilf/temporal_ilf.hpp>
#include <tilf/server/timeline.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace tilf::server {

using ilf::ChangeError;
using ilf::ChangeErrorCode;
using ilf::kMaxTimeSeconds;
using ilf::SnapshotAt;

struct TemporalIlfOptions {
  ilf::DcpOptions dcp;
  std::size_t snapshot_cache = 64;  // snapshot versions kept besides the latest
  // A change's t may be at most this far (seconds) past the server clock: times never decrease
  // along the timeline, so one far-future t would push every later change after it.
  double max_future_skew = 5.0;
  // A checkpoint is stored after every this many events, so the state at any version costs at
  // most this many events read back and applied whatever the timeline's length
  // (bench_timeline, 10^6 events: a random past t took 1.6 ms at p50 with 1024, 0.4 ms with
  // 256; 10^6 / 256 checkpoints are about 4,000 rows).
  std::size_t checkpoint_every = 256;
  // Lights added through post(): each keeps a DCP response (a snapshot's size) for the
  // process's life, also once removed, so both the lights present at once and the additions
  // accepted since start are bounded (ChangeError Limit beyond).
  std::size_t max_lights = 64;
  std::size_t max_added_lights = 256;
};

// A change as the service takes it, from the HTTP layer (parse_change) or a tracking session.
struct Change {
  LightState lights;                 // as read or tracked; post() validates it
  std::optional<std::int64_t> t_ns;  // unset: now, clamped up to the timeline's end
  // What the timeline stores (and GET /v1/timeline shows): the light-state JSON as posted.
  // Null: to_json(lights).
  nlohmann::json posted;
};

// The body of POST /v1/changes as a Change: a light-state object, optionally with "t" (seconds
// since the Unix epoch, in [0, kMaxTimeSeconds]); additions and removals are not changes of
// this kind. Throws ChangeError naming the field.
Change parse_change(const nlohmann::json& body);
// The body of POST /v1/lights as a Change adding that light: one light in the scene format
// (docs/scene-format.md, read by parse_light, errors naming its fields: "position"), an id of
// 1 to 64 of [A-Za-z0-9_.-], optionally "t" as above. Stored as {"add": the light}.
Change parse_light_addition(const nlohmann::json& body);
// DELETE /v1/lights/{id} as a Change removing that light; stored as {"remove": id}.
Change light_removal(const std::string& id, std::optional<std::int64_t> t_ns);

struct Accepted {
  std::int64_t event_id = 0;
  std::int64_t version = 0;  // the snapshot version that will include it (= event_id)
  std::int64_t t_ns = 0;
  // The change matched the accepted state already: no event was stored; event_id, version and
  // t_ns are those of the timeline's last event (0 for the capture).
  bool unchanged = false;
};

struct TemporalStats {
  std::int64_t events = 0;           // on the timeline
  std::int64_t applied_version = 0;  // the worker's latest snapshot
  std::uint64_t dcp_runs = 0;
  std::uint64_t coalesced = 0;           // events folded into another event's DCP run
  std::uint64_t rays = 0;                // cast by DCP runs
  std::uint64_t recomputed = 0;          // snapshots computed on demand (cache misses)
  std::size_t snapshot_cache_bytes = 0;  // the cached snapshots' fields
  double last_dcp_seconds = 0.0;
};

class TemporalIlf {
 public:
  // capture_state: the light state the probes were taken under. Replays the timeline's stored
  // events (their snapshots recompute identically), then starts the worker. A stored event
  // that no longer fits the ILF's lights is a TimelineError: nothing is dropped.
  TemporalIlf(const Scene& room, std::shared_ptr<const ilf::Ilf> ilf,
              const LightState& capture_state, Timeline& timeline,
              const TemporalIlfOptions& options = {});
  ~TemporalIlf();  // stops and joins the worker
  TemporalIlf(const TemporalIlf&) = delete;
  TemporalIlf& operator=(const TemporalIlf&) = delete;

  // Returns once the event is durable and visible in lights(). t at most max_future_skew past
  // the clock. Throws ChangeError for a refused change, TimelineError when the commit failed
  // (the change was not stored and can be sent again); either way nothing changes.
  // Thread-safe.
  Accepted post(const Change& change, const std::string& source);

  // The snapshot at time t (ns): the latest event with t_ns ≤ t.
  SnapshotAt at(std::int64_t t_ns);
  SnapshotAt latest() const;  // the worker's newest (never waits for a DCP run)
  // The timeline's last event as accepted (in memory: no read of the store).
  ilf::Version last_event() const;

  // Blocks until the worker has applied version (or later), or the timeout passes.
  bool wait_applied(std::int64_t version, std::chrono::milliseconds timeout) const;
  // Blocks until the timeline holds an event after after_id (or the timeout passes, or
  // shutdown); returns the timeline's last id.
  std::int64_t wait_event(std::int64_t after_id, std::chrono::milliseconds timeout) const;

  // Every light's full state as accepted (the timeline's end, durable events only).
  LightState lights() const;
  // The model of a light present there (type, geometry, emission and state), if any.
  std::optional<Light> light(const std::string& id) const;
  // The same for the lights at version 0 (the capture).
  LightState lights_at_capture() const;

  const Timeline& timeline() const { return timeline_; }
  bool timeline_failing() { return timeline_.failing(); }
  // The worker has applied every event the timeline held when this process started (a replica
  // started late has replayed it): frames at any t need no catch-up.
  bool ready() const;
  const ilf::Ilf& ilf() const;
  const Scene& room() const;
  TemporalStats stats() const;
  const ilf::DcpPrecomputeReport& precompute_report() const;

 private:
  struct State;
  Timeline& timeline_;
  std::unique_ptr<State> s_;
};

}  // namespace tilf::server
