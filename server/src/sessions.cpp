#include <spdlog/spdlog.h>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/source_policy.hpp>
#include <tilf/server/sessions.hpp>
#include <tilf/server/timeline.hpp>
#include <tilf/server/tracking_run.hpp>
#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/tracker_exposure.hpp>

#include "session_store.hpp"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <random>
#include <set>
#include <thread>

namespace tilf::server {
namespace {

// Random, so that ids of a restarted service do not repeat the sources already on the
// timeline ("session/<id>").
std::string new_session_id() {
  static std::mutex mutex;
  static std::mt19937_64 rng{std::random_device{}()};
  const std::lock_guard lock(mutex);
  static constexpr char kHex[] = "0123456789abcdef";
  std::string id(8, '0');
  for (char& c : id)
    c = kHex[rng() % 16];
  return id;
}

SessionError limit_error(std::size_t max_running) {
  return SessionError("limit", "",
                      "at most " + std::to_string(max_running) + " sessions can run at once");
}

}  // namespace

const char* session_state_name(SessionState state) {
  switch (state) {
    case SessionState::Running:
      return "running";
    case SessionState::Finished:
      return "finished";
    case SessionState::Stopped:
      return "stopped";
    case SessionState::Failed:
      return "failed";
  }
  return "unknown";
}

nlohmann::json SessionInfo::to_json() const {
  nlohmann::json j = {{"id", id},
                      {"source", source},
                      {"state", session_state_name(state)},
                      {"frames", frames},
                      {"changes", changes},
                      {"rejected", rejected},
                      {"lost", lost},
                      {"found", found},
                      {"fps", fps},
                      {"started", static_cast<double>(started_ns) * 1e-9},
                      {"ended", ended_ns > 0 ? nlohmann::json(static_cast<double>(ended_ns) * 1e-9)
                                             : nlohmann::json(nullptr)},
                      {"lost_lights", lost_lights}};
  if (!owner.empty()) j["owner"] = owner;
  if (!error.empty()) j["error"] = error;
  if (!last_rejection.empty()) j["last_rejection"] = last_rejection;
  return j;
}

struct Sessions::Prepared {
  std::unique_ptr<capture::FrameSource> source;
  std::unique_ptr<tracking::LightTracker> tracker;
  std::optional<double> exposure;  // the request's, else what settling the source found
};

struct Sessions::Session {
  mutable std::mutex mutex;
  mutable std::condition_variable ended;
  SessionInfo info;
  SessionRequest request;  // as asked
  // The time base (sessions.hpp header comment); first_wall_ns 0 until the first frame.
  std::int64_t first_frame_ns = 0, first_wall_ns = 0;
  std::int64_t frames_before = 0;        // done by the replicas before this one; fixed
  std::shared_ptr<SessionLease> lease;   // the hold; the steward publishes through a copy
  std::atomic<bool> handed_over{false};  // ends here but goes on elsewhere: not finished
  std::mutex join_mutex;                 // stop() and stop_all() may race to join
  std::jthread thread;                   // last: joined before the rest is destroyed

  void request_stop() {
    const std::lock_guard lock(join_mutex);
    thread.request_stop();
  }
  void join() {
    const std::lock_guard lock(join_mutex);
    if (thread.joinable()) thread.join();
  }

  SessionInfo snapshot() const {
    const std::lock_guard lock(mutex);
    return info;
  }
  SessionRecord record() const {  // mutex held
    return {info, request, first_frame_ns, first_wall_ns};
  }
  bool running() const {
    const std::lock_guard lock(mutex);
    return info.state == SessionState::Running;
  }
  // Listed as this process's: not while it ends here to go on elsewhere.
  bool listed_here() const { return !handed_over; }
  void run(std::stop_token stop, Prepared prepared, const ChangeSink& sink);
  void end(SessionState state, const std::string& error);
};

Sessions::Sessions(ChangeSink sink, const SessionsOptions& options, PriorSource prior)
    : sink_(std::move(sink)),
      options_(options),
      policy_(options.media_root),
      prior_(std::move(prior)),
      store_(options.shared_db ? pg_session_store(*options.shared_db, options.keep_finished)
                               : solo_session_store()) {
  if (store_->shared()) steward_ = std::jthread([this](std::stop_token stop) { steward(stop); });
}

Sessions::~Sessions() {
  stop_all();
}

Sessions::Prepared Sessions::prepare(const SessionRequest& request) const {
  if (request.source.empty())
    throw SessionError("invalid", "source", "source: give a frame-source URI");
  if (request.max_frames < 0)
    throw SessionError("invalid", "max_frames", "max_frames: must be >= 0");
  if (request.exposure && !(*request.exposure > 0.0 && std::isfinite(*request.exposure)))
    throw SessionError("invalid", "exposure", "exposure: must be a positive number");
  tracking::TrackingConfig config;
  try {
    config = tracking::parse_tracking_config(request.config);
  } catch (const tracking::TrackingConfigError& e) {
    const std::string field = e.field().empty() ? "config" : "config." + e.field();
    throw SessionError("invalid", field, field + ": " + e.message());
  } catch (const nlohmann::json::exception& e) {
    throw SessionError("invalid", "config", std::string("config: ") + e.what());
  }
  Prepared p;
  try {
    p.source = capture::open_frame_source(request.source, policy_);
  } catch (const std::exception& e) {  // FrameSourceError, or a device library's own
    throw SessionError("invalid", "source", std::string("source: ") + e.what());
  }
  // A live camera is locked as camera.lock asks (the time it took scales the exposure); one
  // without camera.lock is tracked, but the log says its brightness is an estimate.
  p.exposure = request.exposure;
  try {
    const tracking::TrackerExposure e = tracking::settle_exposure(*p.source, config.camera, true);
    if (!p.exposure) p.exposure = e.exposure;
    if (e.estimating) {
      spdlog::warn("session source {}: {}", request.source, e.message);
    } else {
      spdlog::info("session source {}: {}", request.source, e.message);
    }
  } catch (const std::exception& e) {
    throw SessionError("invalid", "config.camera.lock",
                       std::string("config.camera.lock: ") + e.what());
  }
  p.tracker = std::make_unique<tracking::LightTracker>(std::move(config));
  if (prior_) {
    if (const std::optional<LightState> prior = prior_()) p.tracker->set_prior(*prior);
  }
  return p;
}

std::string Sessions::start(const SessionRequest& request) {
  // The limit counts every session not yet ended; checked again under the lock below, since
  // opening a device can take a while and must not hold it.
  if (running() >= options_.max_running) throw limit_error(options_.max_running);
  Prepared prepared = prepare(request);
  auto session = std::make_shared<Session>();
  session->request = request;
  const std::lock_guard lock(mutex_);
  if (running_locked() >= options_.max_running) throw limit_error(options_.max_running);
  session->info.source = request.source;
  session->info.started_ns = wall_clock_ns();
  session->info.owner = store_->owner();
  while (!session->lease) {
    std::string id = new_session_id();
    if (std::any_of(sessions_.begin(), sessions_.end(),
                    [&](const auto& s) { return s->info.id == id; }))
      continue;
    session->info.id = std::move(id);
    session->lease = store_->create(session->record());  // nullptr: another replica's id
  }
  launch(session, std::move(prepared));
  return session->info.id;
}

void Sessions::launch(const std::shared_ptr<Session>& session, Prepared prepared) {
  session->thread = std::jthread([s = session.get(), prepared = std::move(prepared),
                                  sink = sink_](std::stop_token stop) mutable {
    s->run(std::move(stop), std::move(prepared), sink);
  });
  sessions_.push_back(session);
  forget_old();
}

void Sessions::Session::run(std::stop_token stop, Prepared prepared, const ChangeSink& sink) {
  Session& s = *this;
  const std::string id = s.snapshot().id;
  const auto t0 = std::chrono::steady_clock::now();
  TrackingRunOptions run;
  // frames_before < max_frames: a successor takes over only a session with frames left.
  run.max_frames = request.max_frames > 0 ? request.max_frames - frames_before : 0;
  run.exposure = prepared.exposure;
  TrackingCallbacks callbacks;
  // Only this thread writes the time base (under the mutex, for the steward's reads).
  callbacks.on_frame_start = [&](const capture::Frame& frame) {
    if (s.first_wall_ns != 0) return;
    const std::lock_guard lock(s.mutex);
    s.first_frame_ns = frame.timestamp_ns;
    s.first_wall_ns = wall_clock_ns();
  };
  callbacks.on_event = [&](const tracking::TrackerEvent& ev) {
    if (ev.kind != tracking::TrackerEvent::Kind::Change) {
      const std::lock_guard lock(s.mutex);
      ++(ev.kind == tracking::TrackerEvent::Kind::Lost ? s.info.lost : s.info.found);
      return;
    }
    const std::int64_t t = s.first_wall_ns + (ev.t_ns - s.first_frame_ns);
    try {
      sink(LightState{{ev.state}}, t, id);
      const std::lock_guard lock(s.mutex);
      ++s.info.changes;
    } catch (const std::exception& e) {
      const std::lock_guard lock(s.mutex);
      ++s.info.rejected;
      s.info.last_rejection = e.what();
    }
  };
  callbacks.on_frame = [&](const tracking::LightTracker& t) {
    const double wall =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    const std::lock_guard lock(s.mutex);
    s.info.frames = s.frames_before + t.stats().frames;
    s.info.fps = wall > 0.0 ? static_cast<double>(t.stats().frames) / wall : 0.0;
    s.info.lost_lights = t.lost_lights();
  };
  SessionState state = SessionState::Finished;
  std::string error;
  try {
    run_tracking(*prepared.source, *prepared.tracker, run, callbacks, stop);
    if (stop.stop_requested()) state = SessionState::Stopped;
  } catch (const std::exception& e) {
    state = SessionState::Failed;
    error = e.what();
  }
  try {
    prepared.source->close();
  } catch (const std::exception&) {
    // Closing a failed device may fail too; the session has ended either way.
  }
  end(state, error);
}

// Ends the session here and then in the store, so that no other replica takes over a session
// that has ended; a session handed over publishes its last figures (where to go on) instead.
void Sessions::Session::end(SessionState state, const std::string& error) {
  const bool handing_over = handed_over;  // set before the stop request that ended the run
  SessionRecord last;
  std::shared_ptr<SessionLease> held;
  {
    const std::lock_guard lock(mutex);
    if (handing_over) last = record();  // still running: where to go on
    info.state = state;
    info.error = error;
    info.ended_ns = wall_clock_ns();
    if (!handing_over) last = record();
    held = std::move(lease);
  }
  ended.notify_all();
  try {
    if (handing_over) {
      held->publish(last);
    } else {
      held->finish(last);
    }
  } catch (const std::exception& e) {  // TimelineError: the store is away
    spdlog::warn("session {}: its end could not be recorded: {}", last.info.id, e.what());
  }
}

std::shared_ptr<Sessions::Session> Sessions::find(const std::string& id) const {
  const std::lock_guard lock(mutex_);
  const auto it = std::find_if(sessions_.begin(), sessions_.end(),
                               [&](const auto& s) { return s->info.id == id && s->listed_here(); });
  return it == sessions_.end() ? nullptr : *it;
}

void Sessions::forget_old() {
  std::size_t ended = 0;
  for (const auto& s : sessions_)
    ended += s->running() ? 0 : 1;
  for (auto it = sessions_.begin(); it != sessions_.end() && ended > options_.keep_finished;) {
    if ((*it)->running()) {
      ++it;
      continue;
    }
    it = sessions_.erase(it);  // its thread has returned; the jthread joins at once
    --ended;
  }
}

std::vector<SessionInfo> Sessions::local() const {
  const std::lock_guard lock(mutex_);
  std::vector<SessionInfo> out;
  out.reserve(sessions_.size());
  for (const auto& s : sessions_)
    if (s->listed_here()) out.push_back(s->snapshot());
  return out;
}

std::vector<SessionInfo> Sessions::list() const {
  std::vector<SessionInfo> out = local();
  if (!store_->shared()) return out;
  // The others' rows: this process's own figures are fresher than what it published.
  std::set<std::string> here;
  for (const SessionInfo& i : out)
    here.insert(i.id);
  for (SessionInfo& row : store_->list())
    if (!here.contains(row.id)) out.push_back(std::move(row));
  std::stable_sort(out.begin(), out.end(), [](const SessionInfo& a, const SessionInfo& b) {
    return a.started_ns < b.started_ns;
  });
  return out;
}

std::optional<SessionInfo> Sessions::get(const std::string& id) const {
  if (const auto s = find(id)) return s->snapshot();
  if (!store_->shared()) return std::nullopt;
  return store_->get(id);
}

std::optional<SessionInfo> Sessions::stop(const std::string& id) {
  // Shared, the stop is recorded before anything stops: whoever takes the session over then
  // ends it rather than resuming it. While the store is away this throws (TimelineError) and
  // the session runs on, so that no stop is acknowledged that a replica could undo.
  const bool recorded = store_->shared() && store_->request_stop(id);
  if (const auto s = find(id)) {
    // Joined outside mutex_: the session's last callbacks may still be running.
    s->request_stop();
    s->join();
    return s->snapshot();
  }
  if (!recorded) return std::nullopt;
  // Its replica notices within a poll; one that is gone left it to request_stop().
  const auto deadline = std::chrono::steady_clock::now() + 5 * options_.poll;
  std::optional<SessionInfo> info = store_->get(id);
  while (info && info->state == SessionState::Running &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    info = store_->get(id);
  }
  return info;
}

void Sessions::stop_all() {
  steward_.request_stop();  // no take-over while stopping
  if (steward_.joinable()) steward_.join();
  std::vector<std::shared_ptr<Session>> all;
  {
    const std::lock_guard lock(mutex_);
    all = sessions_;
  }
  for (const auto& s : all) {
    if (store_->shared()) s->handed_over = true;
    s->request_stop();  // all at once, then wait for each
  }
  for (const auto& s : all)
    s->join();
}

bool Sessions::wait(const std::string& id, std::chrono::milliseconds timeout) const {
  const auto s = find(id);
  if (!s) return true;
  std::unique_lock lock(s->mutex);
  return s->ended.wait_for(lock, timeout, [&] { return s->info.state != SessionState::Running; });
}

std::size_t Sessions::running() const {
  const std::lock_guard lock(mutex_);
  return running_locked();
}

std::size_t Sessions::running_locked() const {
  return static_cast<std::size_t>(std::count_if(sessions_.begin(), sessions_.end(),
                                                [](const auto& s) { return s->running(); }));
}

// ---- shared sessions: the steward -------------------------------------------------------

void Sessions::steward(std::stop_token stop) {
  std::mutex mutex;
  std::condition_variable_any wake;
  std::string last_error;  // logged once until it changes or clears
  while (!stop.stop_requested()) {
    try {
      publish_running();
      adopt_orphans();
      if (!last_error.empty()) spdlog::info("sessions: the shared table is reachable again");
      last_error.clear();
    } catch (const TimelineError& e) {
      if (e.what() != last_error) spdlog::warn("sessions: {}", e.what());
      last_error = e.what();
    }
    std::unique_lock lock(mutex);
    wake.wait_for(lock, stop, options_.poll, [] { return false; });
  }
}

void Sessions::publish_running() {
  std::vector<std::shared_ptr<Session>> all;
  {
    const std::lock_guard lock(mutex_);
    all = sessions_;
  }
  for (const auto& s : all) {
    SessionRecord record;
    std::shared_ptr<SessionLease> lease;
    {
      const std::lock_guard lock(s->mutex);
      if (s->info.state != SessionState::Running || s->handed_over || !s->lease) continue;
      record = s->record();
      lease = s->lease;
    }
    SessionLease::Verdict verdict = SessionLease::Verdict::Run;
    try {
      verdict = lease->publish(record);
    } catch (const TimelineError& e) {  // the next round knows whether the hold survived
      spdlog::warn("session {}: figures not published: {}", record.info.id, e.what());
      continue;
    }
    switch (verdict) {
      case SessionLease::Verdict::Run:
        break;
      case SessionLease::Verdict::Stop:
        s->request_stop();  // its thread ends it (and records that)
        break;
      case SessionLease::Verdict::Lost:
        spdlog::warn(
            "session {}: its hold was lost with the database connection; another "
            "replica goes on with it",
            record.info.id);
        s->handed_over = true;
        s->request_stop();
        break;
    }
  }
}

void Sessions::adopt_orphans() {
  std::size_t room = 0;
  std::set<std::string> mine;
  {
    const std::lock_guard lock(mutex_);
    const std::size_t now_running = running_locked();
    if (now_running >= options_.max_running) return;  // a replica at its limit adopts nothing
    room = options_.max_running - now_running;
    for (const auto& s : sessions_)
      if (s->running()) mine.insert(s->info.id);
  }
  for (Orphan& orphan : store_->orphans(room, mine))
    adopt(std::move(orphan));
}

// Opens the orphan's source here, skips the frames done, and goes on with the same time base
// (a recording) or a new one from its next frame (a live source: another camera's clock).
void Sessions::adopt(Orphan orphan) {
  SessionRecord& r = orphan.record;
  const std::int64_t done = r.info.frames;
  spdlog::info("session {}: no replica holds it (its own is gone); going on with it from frame {}",
               r.info.id, done);
  const auto fail = [&](const std::string& error) {
    spdlog::warn("session {}: cannot go on with it: {}", r.info.id, error);
    r.info.state = SessionState::Failed;
    r.info.error = error;
    r.info.ended_ns = wall_clock_ns();
    orphan.lease->finish(r);
  };
  if (r.request.max_frames > 0 && done >= r.request.max_frames) {
    r.info.state = SessionState::Finished;  // it had reached its frame limit
    r.info.ended_ns = wall_clock_ns();
    orphan.lease->finish(r);
    return;
  }
  Prepared prepared;
  std::int64_t skipped = 0;
  try {
    prepared = prepare(r.request);
    skipped = prepared.source->skip(done);
  } catch (const std::exception& e) {  // SessionError, or the source failing while skipping
    fail(e.what());
    return;
  }
  auto session = std::make_shared<Session>();
  session->info = r.info;
  session->info.fps = 0.0;
  session->request = r.request;
  session->frames_before = done;
  if (skipped == done && r.first_wall_ns != 0) {
    session->first_frame_ns = r.first_frame_ns;
    session->first_wall_ns = r.first_wall_ns;
  }
  session->lease = std::move(orphan.lease);
  const std::lock_guard lock(mutex_);
  // A start may have taken the room meanwhile: then the hold goes with `session`, for
  // another replica to take the session.
  if (running_locked() >= options_.max_running) return;
  std::erase_if(sessions_, [&](const auto& s) { return s->info.id == r.info.id; });
  launch(session, std::move(prepared));
}

}  // namespace tilf::server
