#pragma once
// The service's timeline (DESIGN.md §1, §7): every accepted light change as an event,
// append-only, in SQLite (WAL). An event is committed to disk before append() returns, so
// an acknowledged change survives a crash; on start the service resumes from the newest
// checkpoint of the lights and replays the events after it.
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

struct sqlite3;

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
  // Opens the database at path, creating it and its schema if missing (":memory:" for a
  // throwaway one). A file that is not a tilf timeline is refused with a TimelineError.
  explicit Timeline(const std::filesystem::path& path, const TimelineOptions& options = {});
  ~Timeline();
  Timeline(const Timeline&) = delete;
  Timeline& operator=(const Timeline&) = delete;

  // Appends one event and commits it durably (synchronous=FULL). Thread-safe; concurrent
  // appends share one transaction and one sync (group commit).
  TimelineEvent append(std::int64_t t_ns, const std::string& source, const nlohmann::json& state);
  // append() in two steps, for a caller that fixes the order of its events under its own lock
  // but must not hold that lock while the disk syncs: stage() takes the event's place in the
  // order and returns a ticket; commit(ticket) waits until the event is durable and returns
  // it with its id. Events commit in ticket order; whichever caller finds no commit running
  // writes everything staged so far. A failed commit fails (TimelineError) its tickets and
  // every other one staged before it failed, and counts one failure; the next commit reopens
  // the connection and tries again, so the timeline recovers by itself once the disk does.
  // basis: the failures() count the caller validated the event against; if a commit has failed
  // since, the event may depend on events that were never stored, and stage() refuses it.
  std::uint64_t stage(std::int64_t t_ns, const std::string& source, const nlohmann::json& state,
                      std::optional<std::uint64_t> basis = std::nullopt);
  TimelineEvent commit(std::uint64_t ticket);
  std::uint64_t failures() const;  // commits that failed so far
  // True while the last commit failed and none has succeeded since. While failing, it first
  // checks, without waiting, whether the database can be written again (a write lock taken and
  // released), and if so reports recovered; a commit under way is not waited for.
  bool failing();
  std::string last_error() const;  // of the last failed commit ("" if none)
  // Commits: transactions written (each ended by one sync), and events in them.
  struct CommitStats {
    std::int64_t commits = 0, events = 0;
  };
  CommitStats commit_stats() const;

  // Events with from_ns ≤ t_ns ≤ to_ns by (t_ns, id), at most limit of them.
  std::vector<TimelineEvent> range(std::int64_t from_ns, std::int64_t to_ns,
                                   std::size_t limit) const;
  // Events with id > after_id in id order, at most limit of them (SSE resume, replay).
  std::vector<TimelineEvent> after(std::int64_t after_id, std::size_t limit) const;

  // An event's place: its id and time ({0, 0}: none, the capture).
  struct Stamp {
    std::int64_t id = 0, t_ns = 0;
  };
  Stamp last() const;                        // the newest event
  Stamp latest_at(std::int64_t t_ns) const;  // the latest with t_ns <= t (by t, then id)

  // Checkpoints (TemporalIlf's): a light-state JSON kept beside the event it follows, so that
  // the state at a version or on start costs a bounded read. Written in a transaction of its
  // own: a checkpoint lost is only a longer read, never a different state.
  void put_checkpoint(const Stamp& after, const nlohmann::json& state);
  // The newest checkpoint at or before event id.
  std::optional<std::pair<Stamp, nlohmann::json>> checkpoint(std::int64_t id) const;

  std::int64_t last_id() const;
  std::size_t size() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  struct Close {
    void operator()(sqlite3* db) const;
  };
  std::filesystem::path path_;
  TimelineOptions options_;
  std::unique_ptr<sqlite3, Close> db_;
  mutable std::mutex mutex_;  // one connection, used by one thread at a time
  bool reopen_ = false;       // a commit failed: open a fresh connection first (mutex_)
  void reopen();              // mutex_ held

  // Group commit: staged events wait in ticket order until a caller writes them.
  void write(std::vector<std::pair<std::uint64_t, TimelineEvent>>& batch);
  mutable std::mutex stage_mutex_;
  std::condition_variable committed_cv_;
  std::uint64_t next_ticket_ = 1;
  std::vector<std::pair<std::uint64_t, TimelineEvent>> staged_;
  std::map<std::uint64_t, TimelineEvent> committed_;  // until their caller collects them
  std::map<std::uint64_t, std::string> failed_;       // failed tickets, until collected
  bool committing_ = false;
  std::uint64_t failures_ = 0;
  bool failing_ = false;
  std::string last_error_;
  CommitStats stats_;
};

}  // namespace tilf::server
