#pragma once
// The shared timeline store: one PostgreSQL database that every replica of the service appends
// to and follows (DESIGN.md §5b, docs/deploy.md). The total order is the database's: a batch
// takes its ids from a counter row locked for its transaction, so ids are gapless and increase
// in commit order, and a reader that has seen id n has seen every event before it (a plain
// sequence hands out ids before commit, so a reader could pass an id whose event commits
// later). Durable before acknowledged: every commit waits for the WAL to be flushed
// (synchronous_commit on, whatever the server's default). Each commit sends a NOTIFY with its
// last id; a listening connection wakes the replica's follower for the other writers' commits
// (its own it has already), and after a reconnect it reads the counter, so a notification
// missed while away costs nothing: the follower reads by id.
#include <tilf/server/timeline.hpp>

#include <memory>
#include <string>

namespace tilf::server {

class PgTimeline final : public Timeline {
 public:
  // url: a libpq URI ("postgresql://user@host:port/db", "postgresql:///db?host=/run/sock").
  // Connects, creates the schema if missing (replicas starting together take turns), and
  // starts listening. TimelineError, naming the URL without its password, when it is malformed,
  // the database cannot be reached, or holds a newer schema.
  explicit PgTimeline(const std::string& url, const TimelineOptions& options = {});
  ~PgTimeline() override;  // stops listening

  std::vector<TimelineEvent> range(std::int64_t from_ns, std::int64_t to_ns,
                                   std::size_t limit) const override;
  std::vector<TimelineEvent> after(std::int64_t after_id, std::size_t limit) const override;
  Stamp last() const override;
  Stamp latest_at(std::int64_t t_ns) const override;
  void put_checkpoint(const Stamp& after, const nlohmann::json& state) override;
  std::optional<std::pair<Stamp, nlohmann::json>> checkpoint(std::int64_t id) const override;
  std::int64_t last_id() const override;
  std::size_t size() const override;

  bool shared() const override { return true; }
  bool wait_appended(std::int64_t after_id, std::chrono::milliseconds timeout) const override;
  bool reachable() const override;

 private:
  void write(Batch& batch) override;
  bool writable() override;  // the listening connection is up: the next commit reconnects

  struct State;
  std::unique_ptr<State> s_;
};

}  // namespace tilf::server
