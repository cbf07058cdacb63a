#pragma once
// The service's timeline (DESIGN.md §1, §5b, §7): every accepted light change as an event,
// append-only, in a durable store: SQLite (sqlite_timeline.hpp, the default) or PostgreSQL
// (pg_timeline.hpp, shared by replicas). An event is durable before append() returns, so an
// acknowledged change survives a crash; on start the service resumes from the newest checkpoint
// of the lights and replays the events after it. This class holds what both stores share, the
// group commit; each store writes a batch in one transaction of its own.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tilf::server {

struct TimelineEvent {
  std::int64_t id = 0;           // 1, 2, … in acceptance order: the timeline's total order
  std::int64_t t_ns = 0;         // when the change takes effect, ns since the Unix epoch
  std::int64_t received_ns = 0;  // when it was accepted
  std::string source;            // "http", "session/<id>", …
  nlohmann::json state;          // the light-state JSON as accepted
};

class TimelineError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

struct TimelineOptions {
  // How long a commit waits for a lock another connection holds before it fails.
  std::chrono::milliseconds busy_timeout{5000};
};

class Timeline {
 public:
  virtual ~Timeline() = default;
  Timeline(const Timeline&) = delete;
  Timeline& operator=(const Timeline&) = delete;

  // Appends one event and commits it durably. Thread-safe; concurrent appends share one
  // transaction and one sync (group commit).
  TimelineEvent append(std::int64_t t_ns, const std::string& source, const nlohmann::json& state);
  // append() in two steps, for a caller that fixes the order of its events under its own lock
  // but must not hold that lock while the disk syncs: stage() takes the event's place in the
  // order and returns a ticket; commit(ticket) waits until the event is durable and returns
  // it with its id (and its t, which a shared store moves up to its newest event's when
  // another writer got there first). Events commit in ticket order; whichever caller finds no
  // commit running writes everything staged so far. A failed commit fails (TimelineError) its
  // tickets and every other one staged before it failed, and counts one failure; the next
  // commit reconnects and tries again, so the timeline recovers by itself once the store does.
  // basis: the failures() count the caller validated the event against; if a commit has failed
  // since, the event may depend on events that were never stored, and stage() refuses it.
  std::uint64_t stage(std::int64_t t_ns, const std::string& source, const nlohmann::json& state,
                      std::optional<std::uint64_t> basis = std::nullopt);
  TimelineEvent commit(std::uint64_t ticket);
  std::uint64_t failures() const;  // commits that failed so far
  // True while the last commit failed and none has succeeded since, or while the store is
  // unreachable (reachable()). While failing, it first checks, without waiting, whether the
  // store can be written again (writable()), and if so reports recovered; a commit under way is
  // not waited for.
  bool failing();
  std::string last_error() const;  // of the last failed commit ("" if none)
  // Commits: transactions written (each ended by one sync), and events in them.
  struct CommitStats {
    std::int64_t commits = 0, events = 0;
  };
  CommitStats commit_stats() const;

  // Events with from_ns ≤ t_ns ≤ to_ns by (t_ns, id), at most limit of them.
  virtual std::vector<TimelineEvent> range(std::int64_t from_ns, std::int64_t to_ns,
                                           std::size_t limit) const = 0;
  // Events with id > after_id in id order, at most limit of them (SSE resume, replay).
  virtual std::vector<TimelineEvent> after(std::int64_t after_id, std::size_t limit) const = 0;

  // An event's place: its id and time ({0, 0}: none, the capture).
  struct Stamp {
    std::int64_t id = 0, t_ns = 0;
  };
  virtual Stamp last() const = 0;                        // the newest event
  virtual Stamp latest_at(std::int64_t t_ns) const = 0;  // the latest with t_ns <= t (by t, id)

  // Checkpoints (TemporalIlf's): a light-state JSON kept beside the event it follows, so that
  // the state at a version or on start costs a bounded read. Written in a transaction of its
  // own: a checkpoint lost is only a longer read, never a different state.
  virtual void put_checkpoint(const Stamp& after, const nlohmann::json& state) = 0;
  // The newest checkpoint at or before event id.
  virtual std::optional<std::pair<Stamp, nlohmann::json>> checkpoint(std::int64_t id) const = 0;

  virtual std::int64_t last_id() const = 0;
  virtual std::size_t size() const = 0;
  // The store as messages name it: a file's path, a database URL without its password.
  const std::string& name() const { return name_; }

  // Whether other processes append to the same timeline (replicas on one PostgreSQL): events
  // then appear that this process did not stage, and its readers follow them (TemporalIlf).
  virtual bool shared() const { return false; }
  // Of a shared store: blocks until another writer's event after after_id is announced, the
  // store reconnected (a notification may have been missed), or the timeout passes. True when
  // the caller should read after() again.
  virtual bool wait_appended(std::int64_t after_id, std::chrono::milliseconds timeout) const;
  // False while the store is known to be out of reach (a shared store's listening connection
  // is down); an embedded one always is reachable.
  virtual bool reachable() const { return true; }

 protected:
  explicit Timeline(std::string name) : name_(std::move(name)) {}
  using Batch = std::vector<std::pair<std::uint64_t, TimelineEvent>>;
  // Stores the batch in one transaction, durable on return, every event given its id (and t,
  // see commit()). Throws TimelineError with nothing stored (or, when the connection broke
  // during COMMIT, possibly stored: never acknowledged either way).
  virtual void write(Batch& batch) = 0;
  // Whether a write could succeed now, found without waiting.
  virtual bool writable() = 0;

 private:
  std::string name_;
  // Group commit: staged events wait in ticket order until a caller writes them.
  mutable std::mutex stage_mutex_;
  std::condition_variable committed_cv_;
  std::uint64_t next_ticket_ = 1;
  Batch staged_;
  std::map<std::uint64_t, TimelineEvent> committed_;  // until their caller collects them
  std::map<std::uint64_t, std::string> failed_;       // failed tickets, until collected
  bool committing_ = false;
  std::uint64_t failures_ = 0;
  bool failing_ = false;
  std::string last_error_;
  CommitStats stats_;
};

// The clock of the timeline's times: ns since the Unix epoch, now.
std::int64_t wall_clock_ns();

// The store --db names: "postgresql://…" or "postgres://…" (libpq's URI form) is PostgreSQL,
// anything else a SQLite file (created if missing). Throws TimelineError.
std::unique_ptr<Timeline> open_timeline(const std::string& db, const TimelineOptions& options = {});

}  // namespace tilf::server
