#include <tilf/server/pg_timeline.hpp>
#include <tilf/server/sqlite_timeline.hpp>
#include <tilf/server/timeline.hpp>

#include <thread>

namespace tilf::server {

TimelineEvent Timeline::append(std::int64_t t_ns, const std::string& source,
                               const nlohmann::json& state) {
  return commit(stage(t_ns, source, state));
}

std::int64_t wall_clock_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

std::uint64_t Timeline::stage(std::int64_t t_ns, const std::string& source,
                              const nlohmann::json& state, std::optional<std::uint64_t> basis) {
  TimelineEvent e;
  e.t_ns = t_ns;
  e.received_ns = wall_clock_ns();
  e.source = source;
  e.state = state;
  const std::lock_guard lock(stage_mutex_);
  if (basis && *basis != failures_) {
    throw TimelineError("timeline " + name_ +
                        ": an earlier commit failed; the change must be validated again");
  }
  const std::uint64_t ticket = next_ticket_++;
  staged_.emplace_back(ticket, std::move(e));
  return ticket;
}

TimelineEvent Timeline::commit(std::uint64_t ticket) {
  std::unique_lock lock(stage_mutex_);
  for (;;) {
    if (const auto it = committed_.find(ticket); it != committed_.end()) {
      TimelineEvent e = std::move(it->second);
      committed_.erase(it);
      return e;
    }
    if (const auto it = failed_.find(ticket); it != failed_.end()) {
      const std::string message = std::move(it->second);
      failed_.erase(it);
      throw TimelineError(message);
    }
    if (committing_) {
      committed_cv_.wait(lock);
      continue;
    }
    // No commit running: this caller writes everything staged so far, its own event included.
    committing_ = true;
    Batch batch;
    batch.swap(staged_);
    lock.unlock();
    std::string error;
    try {
      write(batch);
    } catch (const TimelineError& e) {
      error = e.what();
    }
    lock.lock();
    committing_ = false;
    if (error.empty()) {
      ++stats_.commits;
      stats_.events += static_cast<std::int64_t>(batch.size());
      failing_ = false;
      for (auto& [t, e] : batch)
        committed_.emplace(t, std::move(e));
    } else {
      // Events staged while this one was written were validated against the failed ones (see
      // stage's basis): they fail too, and the failure count tells later stagers to revalidate.
      ++failures_;
      failing_ = true;
      last_error_ = error;
      const std::string message =
          "timeline " + name_ + ": a commit failed (" + error + "); the change was not stored";
      for (const auto& [t, e] : batch)
        failed_.emplace(t, message);
      for (const auto& [t, e] : staged_)
        failed_.emplace(t, message);
      staged_.clear();
    }
    committed_cv_.notify_all();
  }
}

std::uint64_t Timeline::failures() const {
  const std::lock_guard lock(stage_mutex_);
  return failures_;
}

std::string Timeline::last_error() const {
  const std::lock_guard lock(stage_mutex_);
  return last_error_;
}

bool Timeline::failing() {
  if (!reachable()) return true;
  {
    const std::lock_guard lock(stage_mutex_);
    if (!failing_) return false;
  }
  const bool recovered = writable();
  const std::lock_guard lock(stage_mutex_);
  if (recovered) failing_ = false;
  return failing_;
}

Timeline::CommitStats Timeline::commit_stats() const {
  const std::lock_guard lock(stage_mutex_);
  return stats_;
}

bool Timeline::wait_appended(std::int64_t, std::chrono::milliseconds timeout) const {
  std::this_thread::sleep_for(timeout);  // nobody else writes an embedded store
  return false;
}

std::unique_ptr<Timeline> open_timeline(const std::string& db, const TimelineOptions& options) {
  if (db.starts_with("postgresql://") || db.starts_with("postgres://"))
    return std::make_unique<PgTimeline>(db, options);
  return std::make_unique<SqliteTimeline>(db, options);
}

}  // namespace tilf::server
