#include <spdlog/spdlog.h>
#include <tilf/capture/frame_source.hpp>
#include <tilf/capture/source_policy.hpp>
#include <tilf/server/sessions.hpp>
#include <tilf/server/tracking_run.hpp>
#include <tilf/tracking/light_tracker.hpp>
#include <tilf/tracking/tracker_exposure.hpp>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <random>
#include <thread>

namespace tilf::server {
namespace {

std::int64_t wall_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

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
  if (!error.empty()) j["error"] = error;
  if (!last_rejection.empty()) j["last_rejection"] = last_rejection;
  return j;
}

struct Sessions::Session {
  mutable std::mutex mutex;
  mutable std::condition_variable ended;
  SessionInfo info;
  std::mutex join_mutex;  // stop() and stop_all() may race to join
  std::jthread thread;    // last: joined before the rest is destroyed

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
  bool running() const {
    const std::lock_guard lock(mutex);
    return info.state == SessionState::Running;
  }
  void run(std::stop_token stop, std::unique_ptr<capture::FrameSource> source,
           std::unique_ptr<tracking::LightTracker> tracker, const SessionRequest& request,
           const ChangeSink& sink);
};

Sessions::Sessions(ChangeSink sink, const SessionsOptions& options, PriorSource prior)
    : sink_(std::move(sink)),
      options_(options),
      policy_(options.media_root),
      prior_(std::move(prior)) {}

Sessions::~Sessions() {
  stop_all();
}

std::string Sessions::start(const SessionRequest& request) {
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
  // The limit counts every session not yet ended; checked again under the lock below, since
  // opening a device can take a while and must not hold it.
  if (running() >= options_.max_running) {
    throw SessionError(
        "limit", "",
        "at most " + std::to_string(options_.max_running) + " sessions can run at once");
  }
  std::unique_ptr<capture::FrameSource> source;
  try {
    source = capture::open_frame_source(request.source, policy_);
  } catch (const std::exception& e) {  // FrameSourceError, or a device library's own
    throw SessionError("invalid", "source", std::string("source: ") + e.what());
  }
  // A live camera is locked as camera.lock asks (the time it took scales the exposure); one
  // without camera.lock is tracked, but the log says its brightness is an estimate.
  SessionRequest settled = request;
  try {
    const tracking::TrackerExposure e = tracking::settle_exposure(*source, config.camera, true);
    if (!settled.exposure) settled.exposure = e.exposure;
    if (e.estimating) {
      spdlog::warn("session source {}: {}", request.source, e.message);
    } else {
      spdlog::info("session source {}: {}", request.source, e.message);
    }
  } catch (const std::exception& e) {
    throw SessionError("invalid", "config.camera.lock",
                       std::string("config.camera.lock: ") + e.what());
  }
  auto tracker = std::make_unique<tracking::LightTracker>(std::move(config));
  if (prior_) {
    if (const std::optional<LightState> prior = prior_()) tracker->set_prior(*prior);
  }

  auto session = std::make_shared<Session>();
  const std::lock_guard lock(mutex_);
  const std::size_t now_running = static_cast<std::size_t>(std::count_if(
      sessions_.begin(), sessions_.end(), [](const auto& s) { return s->running(); }));
  if (now_running >= options_.max_running) {
    throw SessionError(
        "limit", "",
        "at most " + std::to_string(options_.max_running) + " sessions can run at once");
  }
  std::string id = new_session_id();
  while (std::any_of(sessions_.begin(), sessions_.end(),
                     [&](const auto& s) { return s->info.id == id; }))
    id = new_session_id();
  session->info.id = id;
  session->info.source = request.source;
  session->info.started_ns = wall_ns();
  session->thread = std::jthread([session = session.get(), source = std::move(source),
                                  tracker = std::move(tracker), request = std::move(settled),
                                  sink = sink_](std::stop_token stop) mutable {
    session->run(std::move(stop), std::move(source), std::move(tracker), request, sink);
  });
  sessions_.push_back(std::move(session));
  forget_old();
  return id;
}

void Sessions::Session::run(std::stop_token stop, std::unique_ptr<capture::FrameSource> source,
                            std::unique_ptr<tracking::LightTracker> tracker,
                            const SessionRequest& request, const ChangeSink& sink) {
  Session& s = *this;
  const std::string id = s.snapshot().id;
  const auto t0 = std::chrono::steady_clock::now();
  std::optional<std::int64_t> first_frame_ns;
  std::int64_t first_wall_ns = 0;
  TrackingRunOptions run;
  run.max_frames = request.max_frames;
  run.exposure = request.exposure;
  TrackingCallbacks callbacks;
  callbacks.on_frame_start = [&](const capture::Frame& frame) {
    if (!first_frame_ns) first_frame_ns = frame.timestamp_ns, first_wall_ns = wall_ns();
  };
  callbacks.on_event = [&](const tracking::TrackerEvent& ev) {
    if (ev.kind != tracking::TrackerEvent::Kind::Change) {
      const std::lock_guard lock(s.mutex);
      ++(ev.kind == tracking::TrackerEvent::Kind::Lost ? s.info.lost : s.info.found);
      return;
    }
    const std::int64_t t = first_wall_ns + (ev.t_ns - first_frame_ns.value_or(ev.t_ns));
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
    s.info.frames = t.stats().frames;
    s.info.fps = wall > 0.0 ? static_cast<double>(s.info.frames) / wall : 0.0;
    s.info.lost_lights = t.lost_lights();
  };
  SessionState end = SessionState::Finished;
  std::string error;
  try {
    run_tracking(*source, *tracker, run, callbacks, stop);
    if (stop.stop_requested()) end = SessionState::Stopped;
  } catch (const std::exception& e) {
    end = SessionState::Failed;
    error = e.what();
  }
  try {
    source->close();
  } catch (const std::exception&) {
    // Closing a failed device may fail too; the session has ended either way.
  }
  {
    const std::lock_guard lock(s.mutex);
    s.info.state = end;
    s.info.error = error;
    s.info.ended_ns = wall_ns();
  }
  s.ended.notify_all();
}

std::shared_ptr<Sessions::Session> Sessions::find(const std::string& id) const {
  const std::lock_guard lock(mutex_);
  const auto it = std::find_if(sessions_.begin(), sessions_.end(),
                               [&](const auto& s) { return s->info.id == id; });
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

std::vector<SessionInfo> Sessions::list() const {
  const std::lock_guard lock(mutex_);
  std::vector<SessionInfo> out;
  out.reserve(sessions_.size());
  for (const auto& s : sessions_)
    out.push_back(s->snapshot());
  return out;
}

std::optional<SessionInfo> Sessions::get(const std::string& id) const {
  const auto s = find(id);
  if (!s) return std::nullopt;
  return s->snapshot();
}

std::optional<SessionInfo> Sessions::stop(const std::string& id) {
  const auto s = find(id);
  if (!s) return std::nullopt;
  // Joined outside mutex_: the session's last callbacks may still be running.
  s->request_stop();
  s->join();
  return s->snapshot();
}

void Sessions::stop_all() {
  std::vector<std::shared_ptr<Session>> all;
  {
    const std::lock_guard lock(mutex_);
    all = sessions_;
  }
  for (const auto& s : all)
    s->request_stop();  // all at once, then wait for each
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
  return static_cast<std::size_t>(std::count_if(sessions_.begin(), sessions_.end(),
                                                [](const auto& s) { return s->running(); }));
}

}  // namespace tilf::server
