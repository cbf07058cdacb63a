#pragma once
// The embedded timeline store (the default): one SQLite file in WAL mode with a full sync per
// commit, so an acknowledged event is on disk.
#include <tilf/server/timeline.hpp>

#include <filesystem>

struct sqlite3;

namespace tilf::server {

class SqliteTimeline final : public Timeline {
 public:
  // Opens the database at path, creating it and its schema if missing (":memory:" for a
  // throwaway one). A file that is not a tilf timeline is refused with a TimelineError.
  explicit SqliteTimeline(const std::filesystem::path& path, const TimelineOptions& options = {});
  ~SqliteTimeline() override;

  std::vector<TimelineEvent> range(std::int64_t from_ns, std::int64_t to_ns,
                                   std::size_t limit) const override;
  std::vector<TimelineEvent> after(std::int64_t after_id, std::size_t limit) const override;
  Stamp last() const override;
  Stamp latest_at(std::int64_t t_ns) const override;
  void put_checkpoint(const Stamp& after, const nlohmann::json& state) override;
  std::optional<std::pair<Stamp, nlohmann::json>> checkpoint(std::int64_t id) const override;
  std::int64_t last_id() const override;
  std::size_t size() const override;
  const std::filesystem::path& path() const { return path_; }

 private:
  void write(Batch& batch) override;
  // A write lock taken and given back at once; a commit holding the connection is not waited
  // for.
  bool writable() override;

  struct Close {
    void operator()(sqlite3* db) const;
  };
  std::filesystem::path path_;
  TimelineOptions options_;
  std::unique_ptr<sqlite3, Close> db_;
  mutable std::mutex mutex_;  // one connection, used by one thread at a time
  bool reopen_ = false;       // a commit failed: open a fresh connection first (mutex_)
  void reopen();              // mutex_ held
};

}  // namespace tilf::server
