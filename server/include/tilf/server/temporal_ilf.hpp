#pragma once
// The temporal ILF (DESIGN.md §1, §5.5): the captured ILF, the durable timeline of light
// changes, and a DCP worker that applies them in timeline order as they arrive.
//
// post() validates a change as a whole against the lights as accepted so far, appends it to
// the timeline (durable before it returns) and wakes the worker. The accepted lights move only
// once an event is on disk; a failed commit refuses its change and the timeline retries on the
// next; a change to the values the lights already have takes no event. The worker takes every event
// that arrived since its last run, folds them (the newest value of each light field wins:
// a burst costs one DCP run; the others are counted as coalesced) and publishes a snapshot
// version = the last event id it applied. Readers get snapshots of any time t: the latest
// event at or before t; versions the worker coalesced away, or evicted from the cache, are
// recomputed on demand. Times are ns since the Unix epoch and never decrease along the
// timeline (an event's t is at least its predecessor's).
#include <tilf/ilf/dcp.hpp>
#include <tilf/server/timeline.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>

namespace tilf::server {

// The latest time a change or a query may name, in seconds since the Unix epoch: int64
// nanoseconds end at 9.22e9 s (year 2262), so t · 1e9 always fits.
inline constexpr double kMaxTimeSeconds = 9.2e9;

struct TemporalIlfOptions {
  ilf::DcpOptions dcp;
  std::size_t snapshot_cache = 64;  // snapshot versions kept besides the latest
  // A change's t may be at most this far (seconds) past the server clock: times never decrease
  // along the timeline, so one far-future t would push every later change after it.
  double max_future_skew = 5.0;
  // The lights' full state is kept after every this many events, so the state at any version
  // costs at most this many applications whatever the timeline's length.
  std::size_t checkpoint_every = 1024;
};

// A rejected change: field() is the JSON path ("lights[0].position", "t"), code() one of
// "invalid" (bad value or type), "unknown_light", "conflict" (t before the timeline's end).
class ChangeError : public std::runtime_error {
 public:
  ChangeError(std::string code, std::string field, const std::string& message)
      : std::runtime_error(message), code_(std::move(code)), field_(std::move(field)) {}
  const std::string& code() const { return code_; }
  const std::string& field() const { return field_; }

 private:
  std::string code_, field_;
};

struct Accepted {
  std::int64_t event_id = 0;
  std::int64_t version = 0;  // the snapshot version that will include it (= event_id)
  std::int64_t t_ns = 0;
  // The change matched the accepted state already: no event was stored; event_id, version and
  // t_ns are those of the timeline's last event (0 for the capture).
  bool unchanged = false;
};

struct SnapshotAt {
  std::int64_t version = 0;  // 0: the captured state
  std::int64_t t_ns = 0;     // of that version's event (0 for the capture)
  ilf::Snapshot snapshot;
};

struct TemporalStats {
  std::int64_t events = 0;           // on the timeline
  std::int64_t applied_version = 0;  // the worker's latest snapshot
  std::uint64_t dcp_runs = 0;
  std::uint64_t coalesced = 0;   // events folded into another event's DCP run
  std::uint64_t rays = 0;        // cast by DCP runs
  std::uint64_t recomputed = 0;  // snapshots computed on demand (cache misses)
  double last_dcp_seconds = 0.0;
};

class TemporalIlf {
 public:
  // captured: the light state the probes were taken under. Replays the timeline's stored
  // events (their snapshots recompute identically), then starts the worker. A stored event
  // that no longer parses against the ILF's lights is a TimelineError: nothing is dropped.
  TemporalIlf(const Scene& room, std::shared_ptr<const ilf::Ilf> ilf, const LightState& captured,
              Timeline& timeline, const TemporalIlfOptions& options = {});
  ~TemporalIlf();  // stops and joins the worker
  TemporalIlf(const TemporalIlf&) = delete;
  TemporalIlf& operator=(const TemporalIlf&) = delete;

  // body: a light-state JSON object, optionally with "t" (seconds since the Unix epoch, in
  // [0, kMaxTimeSeconds] and at most max_future_skew past the clock; default now, clamped up
  // to the timeline's end). Returns once the event is durable and visible in lights(). Throws
  // ChangeError for a refused change, TimelineError when the commit failed (the change was not
  // stored and can be sent again); either way nothing changes. Thread-safe.
  Accepted post(const nlohmann::json& body, const std::string& source);

  // The snapshot at time t (ns): the latest event with t_ns ≤ t.
  SnapshotAt at(std::int64_t t_ns);
  SnapshotAt latest() const;  // the worker's newest (never waits for a DCP run)

  // Blocks until the worker has applied version (or later), or the timeout passes.
  bool wait_applied(std::int64_t version, std::chrono::milliseconds timeout) const;
  // Blocks until the timeline holds an event after after_id (or the timeout passes, or
  // shutdown); returns the timeline's last id.
  std::int64_t wait_event(std::int64_t after_id, std::chrono::milliseconds timeout) const;

  // Every light's full state as accepted (the timeline's end, durable events only), as
  // light-state JSON.
  nlohmann::json lights() const;
  // The same for the lights at version 0 (the capture).
  nlohmann::json captured_lights() const;

  Timeline& timeline() { return timeline_; }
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
