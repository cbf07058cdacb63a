#pragma once
// The service's timeline (DESIGN.md §1, §7): every accepted light change as an event,
// append-only, in SQLite (WAL). An event is committed to disk before append() returns, so
// an acknowledged change survives a crash; on start the service replays the stored events.
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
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

class Timeline {
 public:
  // Opens the database at path, creating it and its schema if missing (":memory:" for a
  // throwaway one). A file that is not a tilf timeline is refused with a TimelineError.
  explicit Timeline(const std::filesystem::path& path);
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
  // writes everything staged so far. A failed commit fails its ticket and every later one:
  // the timeline is then closed to appends until it is opened again.
  std::uint64_t stage(std::int64_t t_ns, const std::string& source, const nlohmann::json& state);
  TimelineEvent commit(std::uint64_t ticket);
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

  std::int64_t last_id() const;
  std::size_t size() const;
  const std::filesystem::path& path() const { return path_; }

 private:
  struct Close {
    void operator()(sqlite3* db) const;
  };
  std::filesystem::path path_;
  std::unique_ptr<sqlite3, Close> db_;
  mutable std::mutex mutex_;  // one connection, used by one thread at a time

  // Group commit: staged events wait in ticket order until a caller writes them.
  void write(std::vector<std::pair<std::uint64_t, TimelineEvent>>& batch);
  mutable std::mutex stage_mutex_;
  std::condition_variable committed_cv_;
  std::uint64_t next_ticket_ = 1;
  std::vector<std::pair<std::uint64_t, TimelineEvent>> staged_;
  std::map<std::uint64_t, TimelineEvent> committed_;  // until their caller collects them
  bool committing_ = false;
  std::string failure_;  // set by a failed commit
  CommitStats stats_;
};

}  // namespace tilf::server
