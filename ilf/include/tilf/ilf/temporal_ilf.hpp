#pragma once
// The temporal ILF, typed (DESIGN.md §1, §5.5): light changes as events with int64 ns times,
// the lights' state and the snapshot at any time t, and a snapshot cache. No JSON, no threads,
// no storage: the service (server/temporal_ilf.hpp) keeps the events durably (SQLite), runs DCP
// on a worker thread and locks around these classes; none of them is synchronised.
//
// Cost does not grow with the timeline: a checkpoint is stored every checkpoint_every events, so
// the state at any version is a lookup and at most checkpoint_every applications, and start-up
// reads one checkpoint and the events after it. Only the events since the last checkpoint stay in
// memory; older ones are read back from the store on demand.
#include <tilf/ilf/dcp.hpp>
#include <tilf/render/light_state.hpp>

#include <cstdint>
#include <deque>
#include <functional>
#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace tilf::ilf {

// The latest time a change or a query may name, in seconds since the Unix epoch: int64
// nanoseconds end at 9.22e9 s (year 2262), so t · 1e9 always fits.
inline constexpr double kMaxTimeSeconds = 9.2e9;

enum class ChangeErrorCode {
  Invalid,       // a bad value or type
  UnknownLight,  // an id the ILF has no light for
  Conflict,      // t before the timeline's last event, or an added light's id exists
  Limit,         // more lights than the service keeps
};
const char* change_error_code_name(ChangeErrorCode code);  // "invalid", "unknown_light", …

// A refused change; field() is the path of the offending value ("lights[0].position", "t").
class ChangeError : public std::runtime_error {
 public:
  ChangeError(ChangeErrorCode code, std::string field, const std::string& message)
      : std::runtime_error(message), code_(code), field_(std::move(field)) {}
  ChangeErrorCode code() const { return code_; }
  const std::string& field() const { return field_; }

 private:
  ChangeErrorCode code_;
  std::string field_;
};

struct LightEvent {
  std::int64_t id = 0;    // 1, 2, … in acceptance order: the timeline's total order
  std::int64_t t_ns = 0;  // when it takes effect, ns since the Unix epoch; never decreases
  LightState change;      // validated (validate_light_state); completed once on the timeline
};

// A version of the lights: the event that made it (id 0, t 0: the capture).
struct Version {
  std::int64_t id = 0;
  std::int64_t t_ns = 0;
};

// The checks a change passes before it is accepted onto `before` (the lights as they stand):
// validate_light_state, then complete() against before, then the DCP's own checks of the
// lights it leaves. Returns the validated, completed change; throws ChangeError (Conflict for
// an addition whose id exists, UnknownLight for a change or removal of a light not there).
LightState accept_change(const LightState& change, const Scene& before, const Dcp& dcp);

// The lights after an event, as one change from the capture: every event up to it composed
// (compose()), so that applying it to the lights at capture, the DCP's included, gives exactly
// what applying the events one by one did. Id 0: the capture, no change.
struct Checkpoint {
  Version version;
  LightState lights;
};

// Where the events are kept (the service: SQLite), read back only for versions before the
// last checkpoint and on start. Every read sees at least the events appended so far.
class EventStore {
 public:
  virtual ~EventStore() = default;
  virtual Version last() const = 0;                 // the newest stored event
  virtual Version at(std::int64_t t_ns) const = 0;  // the latest with t ≤ t_ns
  // Events with id > after_id in id order, at most limit, validated as they were accepted.
  virtual std::vector<LightEvent> after(std::int64_t after_id, std::size_t limit) const = 0;
  // The newest checkpoint stored at or before event id, if any.
  virtual std::optional<Checkpoint> checkpoint(std::int64_t id) const = 0;
};

// The accepted events in timeline order and the lights' state at any of them.
class LightTimeline {
 public:
  // at_capture: a scene holding the lights under the capture state (Dcp::lights_scene()).
  LightTimeline(Scene at_capture, std::size_t checkpoint_every, const EventStore& store);

  // Reads the store from its newest checkpoint on: start-up reads at most about
  // checkpoint_every events whatever the timeline's length. Returns the checkpoints taken on
  // the way (a timeline stored before checkpoints were), for the caller to store.
  std::vector<Checkpoint> resume();

  // Appends an accepted event (completed against lights() here). Its id must be above the
  // last's and its t not before it: ChangeError (Conflict) otherwise, nothing changed. Returns
  // a checkpoint every checkpoint_every events, for the caller to store.
  std::optional<Checkpoint> append(LightEvent event);

  const Scene& at_capture() const { return at_capture_; }
  const Scene& lights() const { return lights_; }  // after every event
  Version last() const { return last_; }

  // The latest version with t_ns ≤ t (the capture's if none).
  Version at(std::int64_t t_ns) const;
  // The lights present after the events up to version id (those added by then, none removed),
  // exactly as applying the events one by one leaves them: what Dcp::predict_lights takes.
  Scene lights_at(std::int64_t id) const;
  // Every light's full state after the events up to version id.
  LightState state_at(std::int64_t id) const;

 private:
  Scene at_capture_, lights_;
  LightState composed_;      // every event so far as one change
  Scene checkpoint_lights_;  // the lights at checkpoint_
  std::size_t every_;
  const EventStore& store_;
  Version last_;
  Checkpoint checkpoint_;           // the newest (id 0: the capture, no lights)
  std::vector<LightEvent> recent_;  // the events after it, completed
};

struct SnapshotAt {
  std::int64_t version = 0;  // 0: the capture state
  std::int64_t t_ns = 0;     // of that version's event (0 for the capture)
  Snapshot snapshot;
};

// Snapshots by version, the oldest forgotten first beyond capacity; version 0 (the capture)
// is always kept.
class SnapshotCache {
 public:
  explicit SnapshotCache(std::size_t capacity) : capacity_(capacity) {}
  std::optional<SnapshotAt> find(std::int64_t version) const;
  void put(const SnapshotAt& snapshot);
  std::size_t bytes() const;  // the cached snapshots' own fields (Snapshot::memory_bytes)

 private:
  std::size_t capacity_;
  std::map<std::int64_t, SnapshotAt> by_version_;
  std::deque<std::int64_t> order_;  // evictable versions, oldest first
};

}  // namespace tilf::ilf
