#include <tilf/server/sqlite_timeline.hpp>

#include <tilf/render/json_parse.hpp>

#include <sqlite3.h>

#include <chrono>
#include <cstdio>

namespace tilf::server {
namespace {

// A prepared statement, finalized on every path out.
class Statement {
 public:
  Statement(sqlite3* db, const char* sql) : db_(db) {
    if (sqlite3_prepare_v2(db, sql, -1, &stmt_, nullptr) != SQLITE_OK)
      throw TimelineError(std::string("timeline: ") + sqlite3_errmsg(db));
  }
  ~Statement() { sqlite3_finalize(stmt_); }
  Statement(const Statement&) = delete;
  Statement& operator=(const Statement&) = delete;

  Statement& bind(int i, std::int64_t v) {
    check(sqlite3_bind_int64(stmt_, i, v));
    return *this;
  }
  Statement& bind(int i, const std::string& v) {
    check(sqlite3_bind_text(stmt_, i, v.data(), static_cast<int>(v.size()), SQLITE_TRANSIENT));
    return *this;
  }
  bool step() {
    const int rc = sqlite3_step(stmt_);
    if (rc == SQLITE_ROW) return true;
    if (rc == SQLITE_DONE) return false;
    throw TimelineError(std::string("timeline: ") + sqlite3_errmsg(db_));
  }
  void reset() {
    sqlite3_reset(stmt_);
    sqlite3_clear_bindings(stmt_);
  }
  std::int64_t integer(int col) const { return sqlite3_column_int64(stmt_, col); }
  std::string text(int col) const {
    const auto* p = sqlite3_column_text(stmt_, col);
    return p != nullptr ? std::string(reinterpret_cast<const char*>(p),
                                      static_cast<std::size_t>(sqlite3_column_bytes(stmt_, col)))
                        : std::string();
  }

 private:
  void check(int rc) const {
    if (rc != SQLITE_OK) throw TimelineError(std::string("timeline: ") + sqlite3_errmsg(db_));
  }
  sqlite3* db_;
  sqlite3_stmt* stmt_ = nullptr;
};

void exec(sqlite3* db, const char* sql) {
  char* err = nullptr;
  if (sqlite3_exec(db, sql, nullptr, nullptr, &err) != SQLITE_OK) {
    const std::string message = err != nullptr ? err : sqlite3_errmsg(db);
    sqlite3_free(err);
    throw TimelineError("timeline: " + message);
  }
}

std::vector<TimelineEvent> read_events(Statement& s) {
  std::vector<TimelineEvent> out;
  while (s.step()) {
    TimelineEvent e;
    e.id = s.integer(0);
    e.t_ns = s.integer(1);
    e.received_ns = s.integer(2);
    e.source = s.text(3);
    try {
      e.state = parse_json(s.text(4));
    } catch (const JsonError& error) {
      // Only tilf writes the column, so this is a damaged or foreign database.
      throw TimelineError("timeline: event " + std::to_string(e.id) +
                          " holds an unreadable state: " + error.what());
    }
    out.push_back(std::move(e));
  }
  return out;
}

std::int64_t clamp_limit(std::size_t limit) {
  return static_cast<std::int64_t>(std::min<std::size_t>(limit, INT64_MAX));
}

// Identifies the database as a tilf timeline (PRAGMA application_id) and versions its schema.
constexpr std::int64_t kApplicationId = 0x74696c66;  // "tilf" = 1953066086
// 2: checkpoints of the lights (a version-1 file gains the table on open).
constexpr std::int64_t kSchemaVersion = 2;

std::int64_t single_integer(sqlite3* db, const char* sql) {
  Statement s(db, sql);
  s.step();
  return s.integer(0);
}

// WAL with a full sync per commit: an acknowledged event is on disk. Refuses databases of
// other programs (their application_id) and newer schemas.
void prepare_schema(sqlite3* db) {
  const std::int64_t id = single_integer(db, "PRAGMA application_id");
  if (id != kApplicationId && single_integer(db, "SELECT count(*) FROM sqlite_master") > 0)
    throw TimelineError("not a tilf timeline (application_id " + std::to_string(id) + ")");
  const std::int64_t version = single_integer(db, "PRAGMA user_version");
  if (version > kSchemaVersion)
    throw TimelineError("schema version " + std::to_string(version) + " is newer than " +
                        std::to_string(kSchemaVersion));
  exec(db, "PRAGMA journal_mode=WAL");
  exec(db, "PRAGMA synchronous=FULL");
  exec(db,
       "CREATE TABLE IF NOT EXISTS events ("
       " id INTEGER PRIMARY KEY AUTOINCREMENT,"
       " t_ns INTEGER NOT NULL,"
       " received_ns INTEGER NOT NULL,"
       " source TEXT NOT NULL,"
       " state TEXT NOT NULL);"
       "CREATE INDEX IF NOT EXISTS events_by_time ON events (t_ns, id);"
       "CREATE TABLE IF NOT EXISTS checkpoints ("
       " id INTEGER PRIMARY KEY,"
       " t_ns INTEGER NOT NULL,"
       " state TEXT NOT NULL);");
  char stamp[96];
  std::snprintf(stamp, sizeof stamp, "PRAGMA application_id=%lld; PRAGMA user_version=%lld;",
                static_cast<long long>(kApplicationId), static_cast<long long>(kSchemaVersion));
  exec(db, stamp);
}

}  // namespace

void SqliteTimeline::Close::operator()(sqlite3* db) const {
  sqlite3_close_v2(db);
}

SqliteTimeline::SqliteTimeline(const std::filesystem::path& path, const TimelineOptions& options)
    : Timeline(path.string()), path_(path), options_(options) {
  sqlite3* raw = nullptr;
  const int rc =
      sqlite3_open_v2(path.c_str(), &raw,
                      SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_FULLMUTEX, nullptr);
  db_.reset(raw);  // closed on every path, even when opening failed
  try {
    if (rc != SQLITE_OK) throw TimelineError(sqlite3_errmsg(raw));
    sqlite3_busy_timeout(raw, static_cast<int>(options_.busy_timeout.count()));
    prepare_schema(raw);
  } catch (const TimelineError& e) {
    std::string message = "timeline ";
    message += path.string();
    message += ": ";
    message += e.what();
    throw TimelineError(message);
  }
}

// A fresh connection to the same file after a failed commit (the schema is there already; the
// journal mode is stored in the file, the sync level is per connection). A connection that
// cannot be opened leaves the old one in place and fails this commit.
void SqliteTimeline::reopen() {
  sqlite3* raw = nullptr;
  const int rc =
      sqlite3_open_v2(path_.c_str(), &raw, SQLITE_OPEN_READWRITE | SQLITE_OPEN_FULLMUTEX, nullptr);
  std::unique_ptr<sqlite3, Close> fresh(raw);
  if (rc != SQLITE_OK) throw TimelineError(std::string("timeline: ") + sqlite3_errmsg(raw));
  sqlite3_busy_timeout(raw, static_cast<int>(options_.busy_timeout.count()));
  exec(raw, "PRAGMA synchronous=FULL");
  db_ = std::move(fresh);
  reopen_ = false;
}

SqliteTimeline::~SqliteTimeline() = default;

bool SqliteTimeline::writable() {
  const std::unique_lock db(mutex_, std::try_to_lock);
  if (!db.owns_lock()) return false;
  bool writable = false;
  try {
    if (reopen_) reopen();
    sqlite3_busy_timeout(db_.get(), 0);
    writable = sqlite3_exec(db_.get(), "BEGIN IMMEDIATE", nullptr, nullptr, nullptr) == SQLITE_OK;
    if (writable) sqlite3_exec(db_.get(), "ROLLBACK", nullptr, nullptr, nullptr);
    sqlite3_busy_timeout(db_.get(), static_cast<int>(options_.busy_timeout.count()));
  } catch (const TimelineError&) {
    writable = false;
  }
  return writable;
}

// One transaction: every event or none, one sync at COMMIT.
void SqliteTimeline::write(Batch& batch) {
  const std::lock_guard lock(mutex_);
  if (reopen_) reopen();
  try {
    exec(db_.get(), "BEGIN IMMEDIATE");
    Statement s(db_.get(),
                "INSERT INTO events (t_ns, received_ns, source, state) VALUES (?, ?, ?, ?)");
    for (auto& [ticket, e] : batch) {
      s.bind(1, e.t_ns).bind(2, e.received_ns).bind(3, e.source).bind(4, e.state.dump());
      s.step();
      s.reset();
      e.id = sqlite3_last_insert_rowid(db_.get());
    }
    exec(db_.get(), "COMMIT");
  } catch (const TimelineError&) {
    sqlite3_exec(db_.get(), "ROLLBACK", nullptr, nullptr, nullptr);
    reopen_ = true;
    throw;
  }
}

std::vector<TimelineEvent> SqliteTimeline::range(std::int64_t from_ns, std::int64_t to_ns,
                                                 std::size_t limit) const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(),
              "SELECT id, t_ns, received_ns, source, state FROM events"
              " WHERE t_ns >= ? AND t_ns <= ? ORDER BY t_ns, id LIMIT ?");
  s.bind(1, from_ns).bind(2, to_ns).bind(3, clamp_limit(limit));
  return read_events(s);
}

std::vector<TimelineEvent> SqliteTimeline::after(std::int64_t after_id, std::size_t limit) const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(),
              "SELECT id, t_ns, received_ns, source, state FROM events"
              " WHERE id > ? ORDER BY id LIMIT ?");
  s.bind(1, after_id).bind(2, clamp_limit(limit));
  return read_events(s);
}

Timeline::Stamp SqliteTimeline::last() const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(), "SELECT id, t_ns FROM events ORDER BY id DESC LIMIT 1");
  return s.step() ? Stamp{s.integer(0), s.integer(1)} : Stamp{};
}

Timeline::Stamp SqliteTimeline::latest_at(std::int64_t t_ns) const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(),
              "SELECT id, t_ns FROM events WHERE t_ns <= ? ORDER BY t_ns DESC, id DESC LIMIT 1");
  s.bind(1, t_ns);
  return s.step() ? Stamp{s.integer(0), s.integer(1)} : Stamp{};
}

void SqliteTimeline::put_checkpoint(const Stamp& after, const nlohmann::json& state) {
  const std::lock_guard lock(mutex_);
  if (reopen_) reopen();
  Statement s(db_.get(), "INSERT OR REPLACE INTO checkpoints (id, t_ns, state) VALUES (?, ?, ?)");
  s.bind(1, after.id).bind(2, after.t_ns).bind(3, state.dump());
  s.step();
}

std::optional<std::pair<Timeline::Stamp, nlohmann::json>> SqliteTimeline::checkpoint(
    std::int64_t id) const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(),
              "SELECT id, t_ns, state FROM checkpoints WHERE id <= ? ORDER BY id DESC LIMIT 1");
  s.bind(1, id);
  if (!s.step()) return std::nullopt;
  const Stamp at{s.integer(0), s.integer(1)};
  try {
    return std::pair{at, parse_json(s.text(2))};
  } catch (const JsonError& error) {
    throw TimelineError("timeline: checkpoint " + std::to_string(at.id) +
                        " holds an unreadable state: " + error.what());
  }
}

std::int64_t SqliteTimeline::last_id() const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(), "SELECT coalesce(max(id), 0) FROM events");
  s.step();
  return s.integer(0);
}

std::size_t SqliteTimeline::size() const {
  const std::lock_guard lock(mutex_);
  Statement s(db_.get(), "SELECT count(*) FROM events");
  s.step();
  return static_cast<std::size_t>(s.integer(0));
}

}  // namespace tilf::server
