#include <spdlog/spdlog.h>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <deque>
#include <map>
#include <optional>
#include <shared_mutex>
#include <thread>

namespace tilf::server {
namespace {

std::int64_t now_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

// Later changes of a light override the fields they set; the others stay.
void fold_into(LightState& into, const LightState& next) {
  for (const LightChange& c : next.lights) {
    auto it = std::find_if(into.lights.begin(), into.lights.end(),
                           [&](const LightChange& x) { return x.id == c.id; });
    if (it == into.lights.end()) {
      into.lights.push_back(c);
      continue;
    }
    if (c.position) it->position = c.position;
    if (c.direction) it->direction = c.direction;
    if (c.intensity) it->intensity = c.intensity;
    if (c.color) it->color = c.color;
    if (c.on) it->on = c.on;
  }
}

}  // namespace

// An accepted event as the snapshots need it (not file-local: TemporalIlf::State holds them).
struct TemporalEvent {
  std::int64_t id = 0, t_ns = 0;
  LightState state;
};

struct TemporalIlf::State {
  TemporalIlfOptions options;
  Scene room;
  std::shared_ptr<const ilf::Ilf> ilf;
  std::unique_ptr<ilf::Dcp> dcp;
  Scene captured_lights;  // the DCP's lights at version 0

  // Accepted side: serialised by post_mutex; events also read by at() under events_mutex.
  std::mutex post_mutex;
  mutable std::shared_mutex events_mutex;
  std::vector<TemporalEvent> events;  // durable events, in id order
  Scene accepted;                     // lights after every accepted event (post_mutex)
  std::int64_t accepted_t = 0;        // time of the last accepted event (post_mutex)
  std::uint64_t accepted_count = 0;   // events accepted by post() (post_mutex)
  std::uint64_t published = 0;        // of those, in events (events_mutex)
  bool publish_failed = false;        // a commit failed (events_mutex)
  std::condition_variable_any published_cv;

  // Worker side.
  std::mutex dcp_mutex;  // the Dcp: the worker's runs and on-demand recomputation
  mutable std::mutex applied_mutex;
  mutable std::condition_variable applied_cv, event_cv;
  std::optional<SnapshotAt> latest;  // set from construction on
  std::map<std::int64_t, SnapshotAt> cache;
  std::deque<std::int64_t> cache_order;
  TemporalStats stats;
  bool stop = false;
  std::thread worker;

  std::int64_t last_event_id() const {
    const std::shared_lock lock(events_mutex);
    return events.empty() ? 0 : events.back().id;
  }

  // Every light's full state after the events up to version (in id order).
  LightState state_at(std::int64_t version) const {
    Scene s = captured_lights;
    const std::shared_lock lock(events_mutex);
    for (const TemporalEvent& e : events) {
      if (e.id > version) break;
      apply_light_state(s, e.state);
    }
    return current_light_state(s);
  }

  void remember(const SnapshotAt& snap) {  // applied_mutex held
    if (cache.emplace(snap.version, snap).second) cache_order.push_back(snap.version);
    while (cache_order.size() > options.snapshot_cache) {
      cache.erase(cache_order.front());
      cache_order.pop_front();
    }
  }

  void run_worker() {
    std::int64_t applied = 0;
    for (;;) {
      {
        std::unique_lock lock(applied_mutex);
        event_cv.wait(lock, [&] { return stop || last_event_id() > applied; });
        if (stop) return;
      }
      // Everything that arrived since the last run, folded into one change.
      LightState folded;
      std::int64_t target = applied, t_ns = 0, count = 0;
      {
        const std::shared_lock lock(events_mutex);
        for (const TemporalEvent& e : events) {
          if (e.id <= applied) continue;
          fold_into(folded, e.state);
          target = e.id, t_ns = e.t_ns, ++count;
        }
      }
      ilf::DcpResult r;
      std::optional<ilf::Snapshot> snap;
      {
        const std::lock_guard lock(dcp_mutex);
        try {
          r = dcp->apply(folded);
        } catch (const std::exception& e) {
          // Validated on acceptance, so this is a bug; the version keeps its predecessor's light.
          spdlog::error("DCP could not apply events up to {}: {}", target, e.what());
        }
        snap = dcp->snapshot();
      }
      applied = target;
      {
        const std::lock_guard lock(applied_mutex);
        latest = SnapshotAt{target, t_ns, *snap};
        remember(*latest);
        stats.applied_version = target;
        ++stats.dcp_runs;
        stats.coalesced += static_cast<std::uint64_t>(count - 1);
        stats.rays += r.rays;
        stats.last_dcp_seconds = r.seconds;
      }
      applied_cv.notify_all();
    }
  }
};

TemporalIlf::TemporalIlf(const Scene& room, std::shared_ptr<const ilf::Ilf> ilf,
                         const LightState& captured, Timeline& timeline,
                         const TemporalIlfOptions& options)
    : timeline_(timeline), s_(std::make_unique<State>()) {
  State& s = *s_;
  s.options = options;
  s.room = room;
  s.ilf = ilf;
  s.dcp = std::make_unique<ilf::Dcp>(ilf, room, captured, options.dcp);
  s.captured_lights = s.dcp->lights_scene();
  s.accepted = s.captured_lights;
  s.latest = SnapshotAt{0, 0, s.dcp->snapshot()};
  s.cache.emplace(0, *s.latest);  // the capture is always at hand (never evicted)

  // Replay: every stored event must still parse; none is dropped silently.
  std::int64_t after = 0;
  for (;;) {
    const std::vector<TimelineEvent> batch = timeline.after(after, 4096);
    if (batch.empty()) break;
    for (const TimelineEvent& e : batch) {
      TemporalEvent ev{e.id, e.t_ns, {}};
      try {
        ev.state = parse_light_state(e.state, s.accepted);
      } catch (const SceneError& err) {
        throw TimelineError("timeline " + timeline.path().string() + ": stored event " +
                            std::to_string(e.id) +
                            " does not fit this ILF's lights: " + err.what());
      }
      apply_light_state(s.accepted, ev.state);
      s.events.push_back(std::move(ev));
      after = e.id;
    }
  }
  s.stats.events = static_cast<std::int64_t>(s.events.size());
  if (!s.events.empty()) s.accepted_t = s.events.back().t_ns;
  s.worker = std::thread([&s] { s.run_worker(); });
}

TemporalIlf::~TemporalIlf() {
  {
    const std::lock_guard lock(s_->applied_mutex);
    s_->stop = true;
  }
  s_->event_cv.notify_all();
  s_->applied_cv.notify_all();
  if (s_->worker.joinable()) s_->worker.join();
}

Accepted TemporalIlf::post(const nlohmann::json& body, const std::string& source) {
  State& s = *s_;
  if (!body.is_object())
    throw ChangeError("invalid", "", "a change must be a JSON object {\"lights\": [...]}");
  nlohmann::json state = body;
  std::optional<std::int64_t> t_ns;
  if (const auto it = state.find("t"); it != state.end()) {
    const double t = it->is_number() ? it->get<double>() : NAN;
    // 1e11 s is in the year 5138: a bound that keeps t·1e9 inside int64.
    if (!std::isfinite(t) || t < 0.0 || t > 1e11)
      throw ChangeError("invalid", "t", "t must be a time in seconds since the Unix epoch");
    t_ns = static_cast<std::int64_t>(std::llround(t * 1e9));
    state.erase(it);
  }

  std::unique_lock lock(s.post_mutex);
  LightState change;
  try {
    change = parse_light_state(state, s.accepted);
  } catch (const SceneError& e) {
    const bool unknown =
        e.field().ends_with(".id") && std::string(e.what()).find("unknown") != std::string::npos;
    throw ChangeError(unknown ? "unknown_light" : "invalid", e.field(), e.what());
  }
  Scene next = s.accepted;
  apply_light_state(next, change);
  try {
    s.dcp->validate(next, change);
  } catch (const ilf::DcpError& e) {
    throw ChangeError("invalid", e.field(), e.what());
  }
  if (t_ns && *t_ns < s.accepted_t) {
    throw ChangeError("conflict", "t",
                      "t is before the timeline's last event (" +
                          std::to_string(static_cast<double>(s.accepted_t) * 1e-9) + " s)");
  }
  const std::int64_t t = t_ns.value_or(std::max(now_ns(), s.accepted_t));
  // The event's place in the order is fixed here; the disk sync happens outside the lock, so
  // concurrent posts share one commit.
  const std::uint64_t ticket = timeline_.stage(t, source, state);
  const std::uint64_t sequence = ++s.accepted_count;
  s.accepted = std::move(next);
  s.accepted_t = t;
  lock.unlock();

  TimelineEvent stored;
  try {
    stored = timeline_.commit(ticket);  // durable from here on
  } catch (const TimelineError&) {
    {
      const std::unique_lock write(s.events_mutex);
      s.publish_failed = true;
    }
    s.published_cv.notify_all();
    throw;
  }
  {
    // Readers see events in acceptance order: wait for the ones accepted before this.
    std::unique_lock write(s.events_mutex);
    s.published_cv.wait(write, [&] { return s.publish_failed || s.published + 1 == sequence; });
    if (s.publish_failed) throw TimelineError("timeline: an earlier event failed to commit");
    s.events.push_back({stored.id, t, std::move(change)});
    s.published = sequence;
  }
  s.published_cv.notify_all();
  {
    const std::lock_guard applied(s.applied_mutex);
    s.stats.events = std::max(s.stats.events, stored.id);
  }
  s.event_cv.notify_all();
  return {stored.id, stored.id, t};
}

SnapshotAt TemporalIlf::at(std::int64_t t_ns) {
  State& s = *s_;
  std::int64_t version = 0, version_t = 0;
  {
    const std::shared_lock lock(s.events_mutex);
    const auto it =
        std::upper_bound(s.events.begin(), s.events.end(), t_ns,
                         [](std::int64_t t, const TemporalEvent& e) { return t < e.t_ns; });
    if (it != s.events.begin()) version = std::prev(it)->id, version_t = std::prev(it)->t_ns;
  }
  {
    const std::lock_guard lock(s.applied_mutex);
    if (const auto it = s.cache.find(version); it != s.cache.end()) return it->second;
  }
  // Coalesced away, evicted or not yet applied: recompute it, then put the worker's state back.
  const LightState target = s.state_at(version);
  std::optional<ilf::Snapshot> snap;
  {
    const std::lock_guard lock(s.dcp_mutex);
    const LightState current = current_light_state(s.dcp->lights_scene());
    s.dcp->apply(target);
    snap = s.dcp->snapshot();
    s.dcp->apply(current);
  }
  const SnapshotAt out{version, version_t, *snap};
  const std::lock_guard lock(s.applied_mutex);
  s.remember(out);
  ++s.stats.recomputed;
  return out;
}

SnapshotAt TemporalIlf::latest() const {
  const std::lock_guard lock(s_->applied_mutex);
  return *s_->latest;
}

bool TemporalIlf::wait_applied(std::int64_t version, std::chrono::milliseconds timeout) const {
  std::unique_lock lock(s_->applied_mutex);
  return s_->applied_cv.wait_for(lock, timeout, [&] {
    return s_->stop || s_->latest->version >= version;
  }) && s_->latest->version >= version;
}

std::int64_t TemporalIlf::wait_event(std::int64_t after_id,
                                     std::chrono::milliseconds timeout) const {
  std::unique_lock lock(s_->applied_mutex);
  s_->event_cv.wait_for(lock, timeout, [&] { return s_->stop || s_->last_event_id() > after_id; });
  return s_->last_event_id();
}

nlohmann::json TemporalIlf::lights() const {
  const std::lock_guard lock(s_->post_mutex);
  return to_json(current_light_state(s_->accepted));
}

nlohmann::json TemporalIlf::captured_lights() const {
  return to_json(current_light_state(s_->captured_lights));
}

const ilf::Ilf& TemporalIlf::ilf() const {
  return *s_->ilf;
}
const Scene& TemporalIlf::room() const {
  return s_->room;
}
TemporalStats TemporalIlf::stats() const {
  const std::lock_guard lock(s_->applied_mutex);
  return s_->stats;
}
const ilf::DcpPrecomputeReport& TemporalIlf::precompute_report() const {
  return s_->dcp->precompute_report();
}

}  // namespace tilf::server
