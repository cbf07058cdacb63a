// Sessions shared by the replicas on one PostgreSQL database (sessions.hpp, session_store.hpp):
// one row per session in tilf_sessions, and the session's advisory lock, held by the replica
// that runs it on a connection of its own for the whole run. The lock is session-level, so
// it goes with that connection when the replica dies; whoever then gets it takes the session
// over. Every write of a runner names its owner and its connection's backend, so a runner
// whose connection broke (its lock released, maybe taken by another replica) writes nothing
// more and learns that it lost the session.
#include <unistd.h>

#include <tilf/render/json_parse.hpp>

#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <random>

#include "pg_connection.hpp"
#include "session_store.hpp"

namespace tilf::server {
namespace {

constexpr const char* kSessionsSchema =
    // Under the timeline schema's transaction lock: concurrent CREATE TABLE IF NOT EXISTS can
    // collide.
    "SELECT pg_advisory_xact_lock(1953066086);"
    "CREATE TABLE IF NOT EXISTS tilf_sessions (id text PRIMARY KEY, request text NOT NULL,"
    " state text NOT NULL, owner text NOT NULL, frames bigint NOT NULL DEFAULT 0,"
    " changes bigint NOT NULL DEFAULT 0, rejected bigint NOT NULL DEFAULT 0,"
    " lost bigint NOT NULL DEFAULT 0, found bigint NOT NULL DEFAULT 0,"
    " fps double precision NOT NULL DEFAULT 0, lost_lights text NOT NULL DEFAULT '[]',"
    " last_rejection text NOT NULL DEFAULT '', error text NOT NULL DEFAULT '',"
    " started_ns bigint NOT NULL, ended_ns bigint NOT NULL DEFAULT 0,"
    " first_frame_ns bigint NOT NULL DEFAULT 0, first_wall_ns bigint NOT NULL DEFAULT 0)";
// The sessions' advisory locks: (this class, the id's key), apart from the one-key locks.
constexpr const char* kLockClass = "1953066087";
constexpr const char* kColumns =
    "id, request, state, owner, frames, changes, rejected, lost, found, fps, lost_lights,"
    " last_rejection, error, started_ns, ended_ns, first_frame_ns, first_wall_ns";
// $1 id, $2 owner, $3 backend: the runner's own row, written from its own connection.
constexpr const char* kOwnRow = " WHERE id = $1 AND owner = $2 AND pg_backend_pid() = $3";
// The figures a runner publishes, $4 on.
constexpr const char* kFigures =
    "frames = $4, changes = $5, rejected = $6, lost = $7, found = $8, fps = $9,"
    " lost_lights = $10, last_rejection = $11, first_frame_ns = $12, first_wall_ns = $13";

// A session id's lock key: FNV-1a, 32 bits, as PostgreSQL's int.
std::string lock_key(const std::string& id) {
  std::uint32_t h = 2166136261u;
  for (const char c : id)
    h = (h ^ static_cast<unsigned char>(c)) * 16777619u;
  return std::to_string(static_cast<std::int32_t>(h));
}

// The replica as owners show it: the host (a pod's name) and a random tag, since replicas on
// one host, or a pod restarted under its old name, must differ.
std::string replica_name() {
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0) host[0] = '\0';
  char name[300];
  std::snprintf(name, sizeof name, "%s/%04x", host[0] != '\0' ? host : "replica",
                std::random_device{}() & 0xffffu);
  return name;
}

const char* state_text(SessionState state) {
  return state == SessionState::Running ? "running" : session_state_name(state);
}

SessionState state_of(const std::string& text) {
  if (text == "finished") return SessionState::Finished;
  if (text == "stopped") return SessionState::Stopped;
  if (text == "failed") return SessionState::Failed;
  return SessionState::Running;  // "running", or "stopping": its runner has yet to stop it
}

nlohmann::json request_json(const SessionRequest& r) {
  nlohmann::json j = {{"source", r.source}, {"config", r.config}, {"max_frames", r.max_frames}};
  if (r.exposure) j["exposure"] = *r.exposure;
  return j;
}

SessionRequest request_of(const nlohmann::json& j) {
  SessionRequest r;
  r.source = j.at("source").get<std::string>();
  r.config = j.at("config");
  r.max_frames = j.at("max_frames").get<std::int64_t>();
  if (j.contains("exposure")) r.exposure = j.at("exposure").get<double>();
  return r;
}

std::string double_text(double v) {
  char text[32];
  std::snprintf(text, sizeof text, "%.17g", v);
  return text;
}

SessionRecord record_of(const PgResult& r, int row, const std::string& name) {
  SessionRecord out;
  SessionInfo& i = out.info;
  i.id = r.text(row, 0);
  try {
    out.request = request_of(parse_json(r.text(row, 1)));
    i.lost_lights = parse_json(r.text(row, 10)).get<std::vector<std::string>>();
  } catch (const std::exception& e) {  // JsonError, or a field of another type
    throw TimelineError("sessions " + name + ": session " + i.id + " is unreadable: " + e.what());
  }
  i.source = out.request.source;
  i.state = state_of(r.text(row, 2));
  i.owner = r.text(row, 3);
  i.frames = r.integer(row, 4);
  i.changes = r.integer(row, 5);
  i.rejected = r.integer(row, 6);
  i.lost = r.integer(row, 7);
  i.found = r.integer(row, 8);
  i.fps = std::strtod(r.text(row, 9).c_str(), nullptr);
  i.last_rejection = r.text(row, 11);
  i.error = r.text(row, 12);
  i.started_ns = r.integer(row, 13);
  i.ended_ns = r.integer(row, 14);
  out.first_frame_ns = r.integer(row, 15);
  out.first_wall_ns = r.integer(row, 16);
  return out;
}

// $1 … $13 of a runner's write: its row, then kFigures.
std::vector<std::string> own_figures(const SessionRecord& r, const std::string& owner,
                                     std::int64_t backend) {
  const SessionInfo& i = r.info;
  return {i.id,
          owner,
          std::to_string(backend),
          std::to_string(i.frames),
          std::to_string(i.changes),
          std::to_string(i.rejected),
          std::to_string(i.lost),
          std::to_string(i.found),
          double_text(i.fps),
          nlohmann::json(i.lost_lights).dump(),
          i.last_rejection,
          std::to_string(r.first_frame_ns),
          std::to_string(r.first_wall_ns)};
}

// The session's lock on conn, without waiting; true if this connection holds it now.
bool try_session_lock(PgConnection& conn, const std::string& id) {
  return conn.exec("SELECT pg_try_advisory_lock($1, $2)", {kLockClass, lock_key(id)}).text(0, 0) ==
         "t";
}

class PgLease final : public SessionLease {
 public:
  PgLease(std::unique_ptr<PgConnection> conn, std::string owner, std::int64_t backend)
      : conn_(std::move(conn)), owner_(std::move(owner)), backend_(backend) {}

  Verdict publish(const SessionRecord& record) override {
    const std::lock_guard lock(mutex_);
    if (!conn_) return done_verdict_;
    const PgResult r = conn_->exec(
        std::string("UPDATE tilf_sessions SET ") + kFigures + kOwnRow + " RETURNING state",
        own_figures(record, owner_, backend_));
    if (r.rows() == 0) return lose();
    return r.text(0, 0) == "stopping" ? Verdict::Stop : Verdict::Run;
  }

  void finish(const SessionRecord& record) override {
    const std::lock_guard lock(mutex_);
    if (!conn_) return;
    std::vector<std::string> params = own_figures(record, owner_, backend_);
    params.insert(params.end(), {state_text(record.info.state), record.info.error,
                                 std::to_string(record.info.ended_ns)});
    const PgResult r =
        conn_->exec(std::string("UPDATE tilf_sessions SET ") + kFigures +
                        ", state = $14, error = $15, ended_ns = $16" + kOwnRow + " RETURNING id",
                    params);
    if (r.rows() == 0) {
      lose();
      return;
    }
    done_verdict_ = Verdict::Run;  // ended: nothing more to do for its thread
    conn_.reset();                 // releases the lock
  }

 private:
  Verdict lose() {
    conn_.reset();
    done_verdict_ = Verdict::Lost;
    return Verdict::Lost;
  }

  std::mutex mutex_;
  std::unique_ptr<PgConnection> conn_;  // holds the lock; reset once ended or lost
  Verdict done_verdict_ = Verdict::Run;
  const std::string owner_;
  const std::int64_t backend_;  // conn_'s: a reconnected conn_ no longer holds the lock
};

class PgSessionStore final : public SessionStore {
 public:
  PgSessionStore(const std::string& url, std::size_t keep_finished)
      : url_(url),
        name_(pg_display_name(url)),
        keep_(std::to_string(keep_finished)),
        owner_(replica_name()),
        conn_(url, name_) {
    conn_.script(kSessionsSchema);
  }

  bool shared() const override { return true; }
  const std::string& owner() const override { return owner_; }

  std::unique_ptr<SessionLease> create(const SessionRecord& record) override {
    auto conn = std::make_unique<PgConnection>(url_, name_);
    const SessionInfo& i = record.info;
    if (!try_session_lock(*conn, i.id)) return nullptr;  // another session's key
    const PgResult r = conn->exec(
        "INSERT INTO tilf_sessions (id, request, state, owner, started_ns) VALUES"
        " ($1, $2, 'running', $3, $4) ON CONFLICT (id) DO NOTHING RETURNING pg_backend_pid()",
        {i.id, request_json(record.request).dump(), owner_, std::to_string(i.started_ns)});
    if (r.rows() == 0) return nullptr;
    // The ended sessions no list shows any more.
    conn->exec(
        "DELETE FROM tilf_sessions WHERE id IN (SELECT id FROM tilf_sessions WHERE state NOT IN"
        " ('running', 'stopping') ORDER BY ended_ns DESC OFFSET $1)",
        {keep_});
    return std::make_unique<PgLease>(std::move(conn), owner_, r.integer(0, 0));
  }

  std::vector<SessionInfo> list() const override {
    const std::lock_guard lock(mutex_);
    const PgResult r = conn_.exec(
        std::string("SELECT ") + kColumns +
            " FROM tilf_sessions WHERE state IN ('running', 'stopping') OR id IN (SELECT id"
            " FROM tilf_sessions WHERE state NOT IN ('running', 'stopping')"
            " ORDER BY ended_ns DESC LIMIT $1) ORDER BY started_ns, id",
        {keep_});
    std::vector<SessionInfo> out;
    for (int row = 0; row < r.rows(); ++row)
      out.push_back(record_of(r, row, name_).info);
    return out;
  }

  std::optional<SessionInfo> get(const std::string& id) const override {
    const std::lock_guard lock(mutex_);
    const std::optional<SessionRecord> r = read(conn_, id);
    if (!r) return std::nullopt;
    return r->info;
  }

  bool request_stop(const std::string& id) override {
    const std::lock_guard lock(mutex_);
    const PgResult r = conn_.exec(
        "UPDATE tilf_sessions SET state = CASE WHEN state = 'running' THEN 'stopping'"
        " ELSE state END WHERE id = $1 RETURNING state",
        {id});
    if (r.rows() == 0) return false;
    if (r.text(0, 0) == "stopping" && try_session_lock(conn_, id)) {
      end_stopping(conn_, id);  // its runner is gone: nobody else would
      conn_.exec("SELECT pg_advisory_unlock($1, $2)", {kLockClass, lock_key(id)});
    }
    return true;
  }

  std::vector<Orphan> orphans(std::size_t n, const std::set<std::string>& mine) override {
    std::vector<Orphan> out;
    for (const std::string& id : unowned(mine)) {
      if (out.size() >= n) break;
      auto conn = std::make_unique<PgConnection>(url_, name_);
      if (!try_session_lock(*conn, id)) continue;  // another replica was quicker
      // Read again under the lock: its runner may have ended it just before it let go.
      std::optional<SessionRecord> r = read(*conn, id);
      if (!r || r->info.state != SessionState::Running) continue;
      const PgResult claimed = conn->exec(
          "UPDATE tilf_sessions SET owner = $2 WHERE id = $1 AND state = 'running'"
          " RETURNING pg_backend_pid()",
          {id, owner_});
      if (claimed.rows() == 0) {
        end_stopping(*conn, id);  // it was being stopped
        continue;
      }
      r->info.owner = owner_;
      out.push_back({std::move(*r),
                     std::make_unique<PgLease>(std::move(conn), owner_, claimed.integer(0, 0))});
    }
    return out;
  }

 private:
  static std::optional<SessionRecord> read(PgConnection& conn, const std::string& id) {
    const PgResult r =
        conn.exec(std::string("SELECT ") + kColumns + " FROM tilf_sessions WHERE id = $1", {id});
    if (r.rows() == 0) return std::nullopt;
    return record_of(r, 0, conn.name());
  }

  static void end_stopping(PgConnection& conn, const std::string& id) {
    conn.exec(
        "UPDATE tilf_sessions SET state = 'stopped', ended_ns = $2 WHERE id = $1"
        " AND state = 'stopping'",
        {id, std::to_string(wall_clock_ns())});
  }

  // Sessions not ended, none of `mine`, whose lock nobody holds, oldest first. Probed on the
  // shared connection (and let go at once), so that a session whose runner is alive costs
  // one query a poll, not a connection.
  std::vector<std::string> unowned(const std::set<std::string>& mine) {
    const std::lock_guard lock(mutex_);
    const PgResult r = conn_.exec(
        "SELECT id FROM tilf_sessions WHERE state IN ('running', 'stopping')"
        " ORDER BY started_ns, id");
    std::vector<std::string> out;
    for (int row = 0; row < r.rows(); ++row) {
      std::string id = r.text(row, 0);
      if (mine.contains(id) || !try_session_lock(conn_, id)) continue;
      conn_.exec("SELECT pg_advisory_unlock($1, $2)", {kLockClass, lock_key(id)});
      out.push_back(std::move(id));
    }
    return out;
  }

  const std::string url_, name_, keep_, owner_;
  mutable std::mutex mutex_;  // conn_: lists, stop requests, probes
  mutable PgConnection conn_;
};

}  // namespace

std::unique_ptr<SessionStore> pg_session_store(const std::string& url, std::size_t keep_finished) {
  return std::make_unique<PgSessionStore>(url, keep_finished);
}

}  // namespace tilf::server
