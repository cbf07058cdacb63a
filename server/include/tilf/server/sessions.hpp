#pragma once
// Live tracking sessions (DESIGN.md §1, §7): each runs a frame source through a LightTracker
// on its own thread and hands every detected light change to a sink (the service posts it
// into the timeline). Alone (a SQLite timeline) a service keeps its sessions in memory only:
// the changes they emitted are what persists. Replicas on one PostgreSQL database share them
// (options.shared_db, pg_sessions.cpp): every replica lists and stops every session, one
// replica at a time runs each (it holds the session's advisory lock), and when that replica
// dies another takes the session over where it stopped.
//
// Times: a change's time is the wall clock at the session's first frame plus the frame's
// capture time since that first frame, so a replayed clip keeps its own pacing on the
// timeline whatever its timestamps' epoch (and whether it is replayed in real time or asap).
#include <tilf/capture/source_policy.hpp>
#include <tilf/render/light_state.hpp>

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

namespace tilf::server {

// A refused start: code() is "invalid" (field() names "source" or "config.<path>") or
// "limit" (too many sessions running).
class SessionError : public std::runtime_error {
 public:
  SessionError(std::string code, std::string field, const std::string& message)
      : std::runtime_error(message), code_(std::move(code)), field_(std::move(field)) {}
  const std::string& code() const { return code_; }
  const std::string& field() const { return field_; }

 private:
  std::string code_, field_;
};

struct SessionRequest {
  std::string source;              // frame-source URI (docs/frame-sources.md)
  nlohmann::json config;           // tracking config document (docs/tracking.md)
  std::int64_t max_frames = 0;     // 0: until the source ends
  std::optional<double> exposure;  // of the frames; unset: the config's
};

enum class SessionState { Running, Finished, Stopped, Failed };
const char* session_state_name(SessionState state);

struct SessionInfo {
  std::string id;
  std::string source;
  SessionState state = SessionState::Running;
  std::string error;                 // why it failed (Failed only)
  std::int64_t frames = 0;           // processed
  std::int64_t changes = 0;          // handed to the sink and taken
  std::int64_t rejected = 0;         // changes the sink refused (last_rejection says why)
  std::int64_t lost = 0, found = 0;  // marker lost/found events
  std::string last_rejection;
  double fps = 0.0;                      // frames per wall-clock second since the start
  std::int64_t started_ns = 0;           // wall clock, ns since the Unix epoch
  std::int64_t ended_ns = 0;             // 0 while running
  std::vector<std::string> lost_lights;  // markers currently lost
  std::string owner;                     // the replica running it (shared sessions only)

  nlohmann::json to_json() const;
};

// change: one light's full state as tracked (typed: no JSON between tracker and timeline);
// t_ns: see the header comment. Throwing rejects the change (counted; the session goes on).
// Called from the sessions' threads.
using ChangeSink =
    std::function<void(const LightState& change, std::int64_t t_ns, const std::string& session_id)>;
// The lights as the service believes them now: the tracker's prior for first sightings.
using PriorSource = std::function<std::optional<LightState>()>;

struct SessionsOptions {
  std::size_t max_running = 4;     // concurrent sessions; start() beyond it is refused
  std::size_t keep_finished = 32;  // ended sessions still listed (oldest forgotten first)
  // Sources come from the network, so they pass capture::SourcePolicy: replay:// files only
  // under this directory (`tilf serve --media-root`); unset: replay:// is refused.
  std::optional<std::filesystem::path> media_root;
  // A PostgreSQL URL (the shared timeline's): sessions are kept in its table tilf_sessions,
  // for every replica on it to list, stop and take over; unset: in this process only.
  std::optional<std::string> shared_db;
  // How often a replica with shared sessions publishes its sessions' figures, looks for stop
  // requests and for sessions whose replica is gone.
  std::chrono::milliseconds poll{1000};
};

class SessionStore;  // session_store.hpp
struct Orphan;

class Sessions {
 public:
  // Throws std::invalid_argument when options.media_root is not a directory, TimelineError
  // when options.shared_db cannot be reached.
  explicit Sessions(ChangeSink sink, const SessionsOptions& options = {}, PriorSource prior = {});
  ~Sessions();  // stops and joins every session
  Sessions(const Sessions&) = delete;
  Sessions& operator=(const Sessions&) = delete;

  // Parses the config and opens the source here (under the source policy), so that a bad URI
  // or config is refused (SessionError) before any thread starts; returns the new session's id.
  std::string start(const SessionRequest& request);

  // In start order. Shared: every replica's, the others' figures as last published
  // (TimelineError while the database is away).
  std::vector<SessionInfo> list() const;
  // The sessions this process runs or ran, in start order (list() when alone).
  std::vector<SessionInfo> local() const;
  std::optional<SessionInfo> get(const std::string& id) const;
  // Stops the session and joins its thread; nullopt for an unknown id. Idempotent. Shared, of
  // a session another replica runs: asks it to stop and waits (a few seconds at most) until
  // it has. Shared, the stop is recorded first: TimelineError, nothing stopped, while the
  // database is away.
  std::optional<SessionInfo> stop(const std::string& id);
  // Stops every session this process runs. Shared, they are handed over rather than ended:
  // left running in the table, for another replica (or this one restarted) to take over.
  void stop_all();
  // Blocks until the session has ended (or the timeout passes); false if still running.
  bool wait(const std::string& id, std::chrono::milliseconds timeout) const;

  std::size_t running() const;  // by this process
  const SessionsOptions& options() const { return options_; }

 private:
  struct Session;
  struct Prepared;
  Prepared prepare(const SessionRequest& request) const;
  // Starts the session's thread and lists it; mutex_ held.
  void launch(const std::shared_ptr<Session>& session, Prepared prepared);
  std::size_t running_locked() const;  // mutex_ held
  std::shared_ptr<Session> find(const std::string& id) const;
  void forget_old();  // mutex_ held
  // Shared sessions: the steward thread's rounds (publish, stop requests, take-overs).
  void steward(std::stop_token stop);
  void publish_running();
  void adopt_orphans();
  void adopt(Orphan orphan);

  ChangeSink sink_;
  SessionsOptions options_;
  capture::SourcePolicy policy_;
  PriorSource prior_;
  std::unique_ptr<SessionStore> store_;
  mutable std::mutex mutex_;
  std::vector<std::shared_ptr<Session>> sessions_;  // this process's, in start order
  std::jthread steward_;                            // last: stopped before the rest goes
};

}  // namespace tilf::server
