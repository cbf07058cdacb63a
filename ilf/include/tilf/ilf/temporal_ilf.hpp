#pragma once
// The temporal ILF, typed (DESIGN.md §1, §5.5): light changes as events with int64 ns times,
// the lights' state and the snapshot at any time t, and a snapshot cache. No JSON, no threads,
// no storage: the service (server/temporal_ilf.hpp) keeps the events durably (SQLite), runs DCP
// on a worker thread and locks around these classes; none of them is synchronised.
//
// Cost does not grow with the timeline: the lights' full state is kept every checkpoint_every
// events, so the state at any version is a binary search and at most checkpoint_every
// applications. In memory per event: its id and time (16 bytes); the changes themselves only
// since the last checkpoint, older ones are read back from the store on demand.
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
  Conflict,      // t before the timeline's last event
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
// lights it leaves. Returns the validated, completed change; throws ChangeError.
LightState accept_change(const LightState& change, const Scene& before, const Dcp& dcp);

// Stored events with id > after_id in id order, at most limit of them, validated (the
// service: parsed back from SQLite). Must return every event appended so far.
using EventReader =
    std::function<std::vector<LightEvent>(std::int64_t after_id, std::size_t limit)>;

// The accepted events in timeline order and the lights' state at any of them.
class LightTimeline {
 public:
  // captured: a scene holding the lights as captured (Dcp::lights_scene()); older: where
  // events before the last checkpoint are read back from.
  LightTimeline(Scene captured, std::size_t checkpoint_every, EventReader older);

  // Appends an accepted event (completed against lights() here). Its id must be above the
  // last's and its t not before it: ChangeError (Conflict) otherwise, nothing changed.
  void append(LightEvent event);

  const Scene& captured() const { return captured_; }
  const Scene& lights() const { return lights_; }  // after every event
  Version last() const { return index_.empty() ? Version{} : index_.back(); }
  std::size_t size() const { return index_.size(); }

  // The latest version with t_ns ≤ t (the capture's if none).
  Version at(std::int64_t t_ns) const;
  // Every light's full state after the events up to version id.
  LightState state_at(std::int64_t id) const;
  // The events with after_id < id ≤ up_to, completed, in order.
  std::vector<LightEvent> events(std::int64_t after_id, std::int64_t up_to) const;

 private:
  std::size_t position(std::int64_t id) const;  // events with an id ≤ id
  // The lights after the first n events; visits, completed, those from position `from` on.
  Scene replay(std::size_t n, std::size_t from,
               const std::function<void(const LightEvent&)>& visit) const;

  Scene captured_, lights_;
  std::size_t every_;
  EventReader older_;
  std::vector<Version> index_;           // every event's id and time
  std::vector<LightState> checkpoints_;  // full state after events [0, (k + 1) · every_)
  std::vector<LightEvent> recent_;       // the events after the last checkpoint
};

struct SnapshotAt {
  std::int64_t version = 0;  // 0: the captured state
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

 private:
  std::size_t capacity_;
  std::map<std::int64_t, SnapshotAt> by_version_;
  std::deque<std::int64_t> order_;  // evictable versions, oldest first
};

}  // namespace tilf::ilf
