#pragma once
// Where Sessions keeps what other replicas need of its sessions (sessions.hpp): nothing when
// it is alone (solo_session_store), the shared table tilf_sessions on PostgreSQL
// (pg_sessions.cpp). The sessions a process runs are always in its own memory (Sessions);
// a store adds the others' and the hold on each session that makes its runner the only one.
#include <tilf/server/sessions.hpp>

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <vector>

namespace tilf::server {

// What a successor needs to go on with a session, besides its figures.
struct SessionRecord {
  SessionInfo info;
  SessionRequest request;  // as asked: a successor opens and settles its source again
  // The time base (sessions.hpp): the first frame's capture time and the wall clock then;
  // first_wall_ns 0 before the first frame.
  std::int64_t first_frame_ns = 0, first_wall_ns = 0;
};

// A process's hold on one session it runs: while it lasts, no other replica takes it over.
class SessionLease {
 public:
  virtual ~SessionLease() = default;  // releases the hold, leaving the session as published
  SessionLease() = default;
  SessionLease(const SessionLease&) = delete;
  SessionLease& operator=(const SessionLease&) = delete;

  enum class Verdict {
    Run,   // go on
    Stop,  // a replica was asked to stop it
    Lost,  // the hold is gone (its connection broke): another replica may run it now
  };
  // Publishes a running session's figures and learns whether to go on. Thread-safe.
  virtual Verdict publish(const SessionRecord& record) = 0;
  // The session's end (state, error, ended_ns and last figures), unless the hold was lost.
  virtual void finish(const SessionRecord& record) = 0;
};

// A session whose runner is gone, held now by this process.
struct Orphan {
  SessionRecord record;
  std::unique_ptr<SessionLease> lease;
};

class SessionStore {
 public:
  virtual ~SessionStore() = default;
  SessionStore() = default;
  SessionStore(const SessionStore&) = delete;
  SessionStore& operator=(const SessionStore&) = delete;

  // Whether other processes share the sessions (then Sessions runs its steward).
  virtual bool shared() const = 0;
  // How this process appears as a session's owner ("" alone).
  virtual const std::string& owner() const = 0;
  // Records a new session this process runs, held from here on; nullptr when its id is taken
  // (the caller draws another).
  virtual std::unique_ptr<SessionLease> create(const SessionRecord& record) = 0;
  // Every session recorded, in start order: the running ones and the newest ended ones.
  virtual std::vector<SessionInfo> list() const = 0;
  virtual std::optional<SessionInfo> get(const std::string& id) const = 0;
  // Asks whoever runs the session to stop it (ends it here if its runner is gone); false for
  // an unknown id.
  virtual bool request_stop(const std::string& id) = 0;
  // At most n running sessions, none of `mine`, whose runner is gone, each now held by this
  // process (and owned by it in the record). Sessions asked to stop are ended instead.
  virtual std::vector<Orphan> orphans(std::size_t n, const std::set<std::string>& mine) = 0;
};

// A process alone: its sessions are in its memory only.
std::unique_ptr<SessionStore> solo_session_store();
// The table tilf_sessions of the PostgreSQL database at url (created if missing); ended
// sessions listed: the newest keep_finished. Throws TimelineError when it cannot be reached.
std::unique_ptr<SessionStore> pg_session_store(const std::string& url, std::size_t keep_finished);

}  // namespace tilf::server
