#include <poll.h>
#include <spdlog/spdlog.h>
#include <tilf/render/json_parse.hpp>
#include <tilf/server/pg_timeline.hpp>

#include <algorithm>
#include <atomic>
#include <charconv>
#include <limits>
#include <span>
#include <thread>

#include "pg_connection.hpp"

namespace tilf::server {
namespace {

// The schema, created once by whichever replica comes first (under a transaction-scoped
// advisory lock, since concurrent CREATE TABLE IF NOT EXISTS can collide). tilf_head is the
// counter row: the last id and time, locked by each commit.
constexpr std::int64_t kPgSchemaVersion = 1;
constexpr const char* kPgSchema[] = {
    "SELECT pg_advisory_xact_lock(1953066086)",  // "tilf"
    "CREATE TABLE IF NOT EXISTS tilf_head ("
    " singleton boolean PRIMARY KEY DEFAULT true CHECK (singleton),"
    " last_id bigint NOT NULL, last_t_ns bigint NOT NULL, schema_version integer NOT NULL)",
    "INSERT INTO tilf_head VALUES (true, 0, 0, 1) ON CONFLICT DO NOTHING",
    "CREATE TABLE IF NOT EXISTS tilf_events (id bigint PRIMARY KEY, t_ns bigint NOT NULL,"
    " received_ns bigint NOT NULL, source text NOT NULL, state text NOT NULL)",
    "CREATE INDEX IF NOT EXISTS tilf_events_by_time ON tilf_events (t_ns, id)",
    "CREATE TABLE IF NOT EXISTS tilf_checkpoints (id bigint PRIMARY KEY, t_ns bigint NOT NULL,"
    " state text NOT NULL)",
};
constexpr const char* kPgChannel = "tilf_events";
// Rows per append statement: 4 parameters each, far below libpq's 65535.
constexpr std::size_t kPgRowsPerInsert = 1000;

std::vector<TimelineEvent> pg_events(const PgResult& r, const std::string& name) {
  std::vector<TimelineEvent> out;
  out.reserve(static_cast<std::size_t>(r.rows()));
  for (int i = 0; i < r.rows(); ++i) {
    TimelineEvent e;
    e.id = r.integer(i, 0);
    e.t_ns = r.integer(i, 1);
    e.received_ns = r.integer(i, 2);
    e.source = r.text(i, 3);
    try {
      e.state = parse_json(r.text(i, 4));
    } catch (const JsonError& error) {
      throw TimelineError("timeline " + name + ": event " + std::to_string(e.id) +
                          " holds an unreadable state: " + error.what());
    }
    out.push_back(std::move(e));
  }
  return out;
}

std::string pg_limit(std::size_t limit) {
  return std::to_string(std::min<std::size_t>(limit, INT64_MAX));
}

// One statement appends n rows ($1.. in fours: t, received, source, state; each t already
// at least the one before it in the batch): it locks the counter row (a concurrent writer
// waits here, and then reads the row as that one committed it), inserts the rows with the next
// ids and each t moved up to the counter's, moves the counter on and queues the NOTIFY. It
// returns the counter as it was, from which the caller knows the ids and times stored.
// synchronous_commit is forced on for its transaction, whatever the server's default: run
// alone (autocommit), the commit that ends it waits for the WAL flush, in one round trip.
// LIMIT 1 keeps the planner's estimate of the counter at one row: unanalysed, it guesses
// hundreds, and the cross joins' cost would start JIT compilation (150-300 ms a statement).
std::string pg_append_sql(std::size_t n) {
  std::string sql =
      "WITH head AS (SELECT last_id, last_t_ns, set_config('synchronous_commit', 'on', true)"
      " FROM tilf_head LIMIT 1 FOR UPDATE), batch(k, t_ns, received_ns, source, state) AS (VALUES ";
  for (std::size_t i = 0; i < n; ++i) {
    char row[112];
    const std::size_t p = 4 * i + 1;
    std::snprintf(row, sizeof row, "%s(%zu, $%zu::bigint, $%zu::bigint, $%zu, $%zu)",
                  i == 0 ? "" : ", ", i + 1, p, p + 1, p + 2, p + 3);
    sql.append(row);
  }
  char tail[640];
  std::snprintf(tail, sizeof tail,
                "), inserted AS (INSERT INTO tilf_events SELECT head.last_id + batch.k,"
                " GREATEST(batch.t_ns, head.last_t_ns), batch.received_ns, batch.source,"
                " batch.state FROM head, batch), moved AS (UPDATE tilf_head SET"
                " last_id = head.last_id + %zu, last_t_ns = GREATEST(head.last_t_ns, $%zu::bigint)"
                " FROM head RETURNING tilf_head.last_id) SELECT head.last_id, head.last_t_ns,"
                " pg_notify('%s', moved.last_id::text) FROM head, moved",
                n, 4 * n + 1, kPgChannel);
  return sql.append(tail);
}

using PgRows = std::span<std::pair<std::uint64_t, TimelineEvent>>;

// Appends the rows with one pg_append_sql statement and gives each the id and t stored: the
// counter's next ids, and its t moved up to the newest before it, in the batch or stored.
void pg_append(PgConnection& c, PgRows rows) {
  if (rows.empty()) return;
  std::vector<std::string> params;
  params.reserve(4 * rows.size() + 1);
  std::int64_t t = std::numeric_limits<std::int64_t>::min();
  for (const auto& [ticket, e] : rows) {
    t = std::max(t, e.t_ns);
    params.push_back(std::to_string(t));
    params.push_back(std::to_string(e.received_ns));
    params.push_back(e.source);
    params.push_back(e.state.dump());
  }
  params.push_back(std::to_string(t));
  const PgResult head = c.exec(pg_append_sql(rows.size()), params);
  std::int64_t id = head.integer(0, 0);
  t = head.integer(0, 1);
  for (auto& [ticket, e] : rows) {
    e.id = ++id;
    e.t_ns = t = std::max(t, e.t_ns);
  }
}

}  // namespace

struct PgTimeline::State {
  State(const std::string& url, const std::string& name)
      : writer(url, name), reader(url, name), listener(url, name) {}

  mutable std::mutex write_mutex;  // writer: commits and checkpoints
  PgConnection writer;
  // The writer's server process: its own commits' notifications wake nobody, since the
  // timeline's caller has those events already (a commit whose answer was lost shows up at the
  // follower's next read by id).
  std::atomic<int> writer_pid{0};
  mutable std::mutex read_mutex;
  mutable PgConnection reader;

  // The listening connection (its thread's only) and what it learnt.
  PgConnection listener;
  mutable std::mutex notify_mutex;
  mutable std::condition_variable notified;
  std::int64_t announced = 0;  // the newest id a NOTIFY or the counter row showed
  bool listening = false;
  bool lost = false;  // the connection was lost since it last listened
  bool stop = false;
  std::thread thread;

  // LISTEN, then the counter row: whatever was committed while it was away is announced.
  void subscribe() {
    listener.exec(std::string("LISTEN ") + kPgChannel);
    const std::int64_t head = listener.exec("SELECT last_id FROM tilf_head").integer(0, 0);
    {
      const std::lock_guard lock(notify_mutex);
      announced = std::max(announced, head);
      if (lost) spdlog::info("timeline {}: listening again (last id {})", listener.name(), head);
      lost = false;
      listening = true;
    }
    notified.notify_all();
  }

  // Waits for notifications until stop; a lost connection is retried every 250 ms.
  void listen_loop() {
    for (;;) {
      {
        std::unique_lock lock(notify_mutex);
        if (stop) return;
      }
      try {
        if (!listening) subscribe();
        poll_once();
      } catch (const TimelineError& e) {
        listener.drop();
        std::unique_lock lock(notify_mutex);
        if (listening) spdlog::warn("{}; trying again every 250 ms", e.what());
        listening = false;
        lost = true;
        notified.notify_all();
        notified.wait_for(lock, std::chrono::milliseconds(250), [&] { return stop; });
      }
    }
  }

  void poll_once() {
    PGconn* c = listener.get();
    pollfd fd{PQsocket(c), POLLIN, 0};
    ::poll(&fd, 1, 200);  // short: stop is noticed quickly
    if (PQconsumeInput(c) == 0 || PQstatus(c) != CONNECTION_OK)
      throw TimelineError("timeline " + listener.name() + ": the listening connection was lost");
    std::int64_t newest = 0;
    while (PGnotify* n = PQnotifies(c)) {
      const std::string_view payload(n->extra);
      std::int64_t id = 0;
      std::from_chars(payload.data(), payload.data() + payload.size(), id);
      if (n->be_pid != writer_pid) newest = std::max(newest, id);
      PQfreemem(n);
    }
    if (newest == 0) return;
    {
      const std::lock_guard lock(notify_mutex);
      announced = std::max(announced, newest);
    }
    notified.notify_all();
  }
};

PgTimeline::PgTimeline(const std::string& url, const TimelineOptions&)
    : Timeline(pg_display_name(url)), s_(std::make_unique<State>(url, name())) {
  PgConnection& c = s_->writer;
  try {
    c.exec("BEGIN");
    for (const char* statement : kPgSchema)
      c.exec(statement);
    c.exec("COMMIT");
  } catch (const TimelineError&) {
    c.drop();
    throw;
  }
  const std::int64_t version = c.exec("SELECT schema_version FROM tilf_head").integer(0, 0);
  if (version > kPgSchemaVersion) {
    throw TimelineError("timeline " + name() + ": schema version " + std::to_string(version) +
                        " is newer than " + std::to_string(kPgSchemaVersion));
  }
  s_->subscribe();
  s_->thread = std::thread([s = s_.get()] { s->listen_loop(); });
}

PgTimeline::~PgTimeline() {
  {
    const std::lock_guard lock(s_->notify_mutex);
    s_->stop = true;
  }
  s_->notified.notify_all();
  s_->thread.join();
}

// A batch of up to kPgRowsPerInsert events is one autocommit statement (pg_append_sql): one
// round trip, its COMMIT the WAL flush. A larger one is chunks of it in one transaction, which
// holds the counter row's lock from the first chunk to COMMIT.
void PgTimeline::write(Batch& batch) {
  const std::lock_guard lock(s_->write_mutex);
  PgConnection& c = s_->writer;
  s_->writer_pid = PQbackendPID(c.get());  // before the commit's notification can arrive
  const PgRows rows(batch);
  if (rows.size() <= kPgRowsPerInsert) return pg_append(c, rows);
  try {
    c.exec("BEGIN");
    for (std::size_t from = 0; from < rows.size(); from += kPgRowsPerInsert)
      pg_append(c, rows.subspan(from, std::min(kPgRowsPerInsert, rows.size() - from)));
    c.exec("COMMIT");
  } catch (const TimelineError&) {
    try {
      if (c.connected()) c.exec("ROLLBACK");
    } catch (const TimelineError&) {
      c.drop();
    }
    throw;
  }
}

bool PgTimeline::writable() {
  return reachable();
}

bool PgTimeline::reachable() const {
  const std::lock_guard lock(s_->notify_mutex);
  return s_->listening;
}

bool PgTimeline::wait_appended(std::int64_t after_id, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(s_->notify_mutex);
  return s_->notified.wait_for(lock, timeout, [&] {
    return s_->stop || s_->announced > after_id;
  }) && s_->announced > after_id;
}

std::vector<TimelineEvent> PgTimeline::range(std::int64_t from_ns, std::int64_t to_ns,
                                             std::size_t limit) const {
  const std::lock_guard lock(s_->read_mutex);
  return pg_events(
      s_->reader.exec("SELECT id, t_ns, received_ns, source, state FROM tilf_events"
                      " WHERE t_ns >= $1 AND t_ns <= $2 ORDER BY t_ns, id LIMIT $3",
                      {std::to_string(from_ns), std::to_string(to_ns), pg_limit(limit)}),
      name());
}

std::vector<TimelineEvent> PgTimeline::after(std::int64_t after_id, std::size_t limit) const {
  const std::lock_guard lock(s_->read_mutex);
  return pg_events(s_->reader.exec("SELECT id, t_ns, received_ns, source, state FROM tilf_events"
                                   " WHERE id > $1 ORDER BY id LIMIT $2",
                                   {std::to_string(after_id), pg_limit(limit)}),
                   name());
}

Timeline::Stamp PgTimeline::last() const {
  const std::lock_guard lock(s_->read_mutex);
  const PgResult r = s_->reader.exec("SELECT last_id, last_t_ns FROM tilf_head");
  return {r.integer(0, 0), r.integer(0, 1)};
}

Timeline::Stamp PgTimeline::latest_at(std::int64_t t_ns) const {
  const std::lock_guard lock(s_->read_mutex);
  const PgResult r = s_->reader.exec(
      "SELECT id, t_ns FROM tilf_events WHERE t_ns <= $1 ORDER BY t_ns DESC, id DESC LIMIT 1",
      {std::to_string(t_ns)});
  return r.rows() > 0 ? Stamp{r.integer(0, 0), r.integer(0, 1)} : Stamp{};
}

// Every replica computes the same checkpoint of an id: the first one stored stays.
void PgTimeline::put_checkpoint(const Stamp& after, const nlohmann::json& state) {
  const std::lock_guard lock(s_->write_mutex);
  s_->writer.exec("INSERT INTO tilf_checkpoints VALUES ($1, $2, $3) ON CONFLICT (id) DO NOTHING",
                  {std::to_string(after.id), std::to_string(after.t_ns), state.dump()});
}

std::optional<std::pair<Timeline::Stamp, nlohmann::json>> PgTimeline::checkpoint(
    std::int64_t id) const {
  const std::lock_guard lock(s_->read_mutex);
  const PgResult r = s_->reader.exec(
      "SELECT id, t_ns, state FROM tilf_checkpoints WHERE id <= $1 ORDER BY id DESC LIMIT 1",
      {std::to_string(id)});
  if (r.rows() == 0) return std::nullopt;
  const Stamp at{r.integer(0, 0), r.integer(0, 1)};
  try {
    return std::pair{at, parse_json(r.text(0, 2))};
  } catch (const JsonError& error) {
    throw TimelineError("timeline " + name() + ": checkpoint " + std::to_string(at.id) +
                        " holds an unreadable state: " + error.what());
  }
}

std::int64_t PgTimeline::last_id() const {
  return last().id;
}

std::size_t PgTimeline::size() const {
  const std::lock_guard lock(s_->read_mutex);
  return static_cast<std::size_t>(
      s_->reader.exec("SELECT count(*) FROM tilf_events").integer(0, 0));
}

}  // namespace tilf::server
