#include <spdlog/spdlog.h>
#include <tilf/render/scene_loader.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstdio>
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
// The posted state with each completed tangent written beside its direction (the rest as
// posted).
void with_tangents(nlohmann::json& state, const LightState& change) {
  auto& lights = state["lights"];
  for (std::size_t i = 0; i < change.lights.size() && i < lights.size(); ++i) {
    if (const auto& t = change.lights[i].tangent; t && !lights[i].contains("tangent"))
      lights[i]["tangent"] = {t->x, t->y, t->z};
  }
}

bool same_lights(const Scene& a, const Scene& b) {
  return to_json(current_light_state(a)) == to_json(current_light_state(b));
}

// A change's "t" as ns: seconds since the Unix epoch, representable, and not so far ahead of
// the clock that it would hold back every later change.
std::int64_t change_time(const nlohmann::json& value, double max_future_skew) {
  const double t = value.is_number() ? value.get<double>() : NAN;
  if (!std::isfinite(t) || t < 0.0 || t > kMaxTimeSeconds) {
    throw ChangeError("invalid", "t",
                      "t must be a time in seconds since the Unix epoch, in [0, 9.2e9]");
  }
  const auto ns = static_cast<std::int64_t>(std::llround(t * 1e9));
  const double ahead = static_cast<double>(ns - now_ns()) * 1e-9;
  if (ahead > max_future_skew) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "t is %.3f s past the server clock; at most %g s ahead is accepted", ahead,
                  max_future_skew);
    throw ChangeError("invalid", "t", buf);
  }
  return ns;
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

  // Accepted side. post_mutex serialises posts and guards what a new change is validated
  // against: pending, the lights after every staged event (stored or on its way to disk), its
  // time, and the timeline's failure count it is valid for.
  std::mutex post_mutex;
  Scene pending;
  std::int64_t pending_t = 0;
  std::uint64_t basis = 0;
  // The durable side (events_mutex): events and the lights after them move only once an event
  // is on disk, in ticket order; inflight holds the staged events until then.
  struct Inflight {
    std::int64_t t_ns = 0;
    LightState change;
    std::optional<std::int64_t> id;  // set once committed
  };
  mutable std::shared_mutex events_mutex;
  std::vector<TemporalEvent> events;  // durable events, in id order
  // The lights' full state after events [0, (k + 1) · options.checkpoint_every), for state_at.
  std::vector<LightState> checkpoints;
  Scene accepted;                              // lights after every durable event
  std::int64_t accepted_t = 0;                 // time of the last durable event
  std::map<std::uint64_t, Inflight> inflight;  // by ticket
  std::condition_variable_any published_cv;    // inflight shrank

  // Publishes the committed events at the front of inflight (events_mutex held).
  void drain() {
    while (!inflight.empty() && inflight.begin()->second.id) {
      Inflight& e = inflight.begin()->second;
      apply_light_state(accepted, e.change);
      accepted_t = e.t_ns;
      record({*e.id, e.t_ns, std::move(e.change)}, accepted);
      inflight.erase(inflight.begin());
    }
  }

  // Worker side.
  // The Dcp: the worker's runs (exclusive) and predictions for reads at past times (shared).
  std::shared_mutex dcp_mutex;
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

  // The first durable event with an id above `id` (events_mutex held): ids increase.
  std::vector<TemporalEvent>::const_iterator after_id(std::int64_t id) const {
    return std::upper_bound(events.begin(), events.end(), id,
                            [](std::int64_t v, const TemporalEvent& e) { return v < e.id; });
  }

  // Every light's full state after the events up to version (in id order): from the nearest
  // checkpoint at or before it, so the cost does not grow with the timeline.
  LightState state_at(std::int64_t version) const {
    const std::shared_lock lock(events_mutex);
    const auto end = after_id(version);
    const auto n = static_cast<std::size_t>(end - events.begin());
    Scene s = captured_lights;
    std::size_t from = 0;
    if (const std::size_t c = n / every(); c > 0) {
      apply_light_state(s, checkpoints[c - 1]);
      from = c * every();
    }
    for (auto it = events.begin() + static_cast<std::ptrdiff_t>(from); it != end; ++it)
      apply_light_state(s, it->state);
    return current_light_state(s);
  }

  // Appends a durable event (events_mutex held), and every checkpoint_every events the
  // lights' full state after it.
  void record(TemporalEvent e, const Scene& after) {
    events.push_back(std::move(e));
    if (events.size() % every() == 0) checkpoints.push_back(current_light_state(after));
  }
  std::size_t every() const { return std::max<std::size_t>(options.checkpoint_every, 1); }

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
        for (auto it = after_id(applied); it != events.end(); ++it) {
          folded = compose(folded, it->state);
          target = it->id, t_ns = it->t_ns, ++count;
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
  s.basis = timeline.failures();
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
        // Completed, so that the worker's merged changes orient lights as these, one by one,
        // do (events stored before tangents were recorded have none).
        ev.state = complete(parse_light_state(e.state, s.accepted), s.accepted);
      } catch (const SceneError& err) {
        throw TimelineError("timeline " + timeline.path().string() + ": stored event " +
                            std::to_string(e.id) +
                            " does not fit this ILF's lights: " + err.what());
      }
      apply_light_state(s.accepted, ev.state);
      s.record(std::move(ev), s.accepted);
      after = e.id;
    }
  }
  s.stats.events = static_cast<std::int64_t>(s.events.size());
  if (!s.events.empty()) s.accepted_t = s.events.back().t_ns;
  s.pending = s.accepted;
  s.pending_t = s.accepted_t;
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
    t_ns = change_time(*it, s.options.max_future_skew);
    state.erase(it);
  }

  for (;;) {
    std::unique_lock lock(s.post_mutex);
    // After a failed commit pending may hold changes that were never stored: once every post
    // staged before the failure has settled, validate against what is durable again.
    if (const std::uint64_t failures = timeline_.failures(); failures != s.basis) {
      std::unique_lock durable(s.events_mutex);
      s.published_cv.wait(durable, [&] { return s.inflight.empty(); });
      s.pending = s.accepted;
      s.pending_t = s.accepted_t;
      s.basis = failures;
    }
    LightState change;
    try {
      change = complete(parse_light_state(state, s.pending), s.pending);
    } catch (const SceneError& e) {
      const bool unknown =
          e.field().ends_with(".id") && std::string(e.what()).find("unknown") != std::string::npos;
      throw ChangeError(unknown ? "unknown_light" : "invalid", e.field(), e.what());
    }
    Scene next = s.pending;
    apply_light_state(next, change);
    try {
      s.dcp->validate(next, change);
    } catch (const ilf::DcpError& e) {
      throw ChangeError("invalid", e.field(), e.what());
    }
    if (t_ns && *t_ns < s.pending_t) {
      throw ChangeError("conflict", "t",
                        "t is before the timeline's last event (" +
                            std::to_string(static_cast<double>(s.pending_t) * 1e-9) + " s)");
    }
    if (same_lights(next, s.pending)) {
      // Changes nothing: no event, no version. If a change still on its way to disk is what set
      // these values, answer once it is stored (or start again if it fails).
      std::unique_lock durable(s.events_mutex);
      Scene after = s.accepted;
      apply_light_state(after, change);
      if (same_lights(after, s.accepted) || s.inflight.empty()) {
        const std::int64_t last = s.events.empty() ? 0 : s.events.back().id;
        return {last, last, s.accepted_t, true};
      }
      const std::uint64_t newest = s.inflight.rbegin()->first;
      lock.unlock();
      s.published_cv.wait(durable,
                          [&] { return s.inflight.empty() || s.inflight.begin()->first > newest; });
      continue;
    }
    const std::int64_t t = t_ns.value_or(std::max(now_ns(), s.pending_t));
    // The event's place in the order is fixed here; the disk sync happens outside the lock, so
    // concurrent posts share one commit. A stage refused (a commit failed meanwhile) changes
    // nothing.
    // Stored with the tangents completed: a replay merges them as exactly as the worker does.
    with_tangents(state, change);
    const std::uint64_t ticket = timeline_.stage(t, source, state, s.basis);
    {
      const std::unique_lock durable(s.events_mutex);
      s.inflight.emplace(ticket, State::Inflight{t, change, std::nullopt});
    }
    s.pending = std::move(next);
    s.pending_t = t;
    lock.unlock();

    TimelineEvent stored;
    try {
      stored = timeline_.commit(ticket);  // durable from here on
    } catch (const TimelineError&) {
      {
        const std::unique_lock durable(s.events_mutex);
        s.inflight.erase(ticket);  // every later event of this basis fails too
        s.drain();
      }
      s.published_cv.notify_all();
      throw;
    }
    {
      // Readers see events in ticket order: publish this one and any committed before it, or
      // wait until the posts before it have published theirs (and so this one).
      std::unique_lock durable(s.events_mutex);
      s.inflight.at(ticket).id = stored.id;
      s.drain();
      s.published_cv.notify_all();
      s.published_cv.wait(durable, [&] { return !s.inflight.contains(ticket); });
    }
    {
      const std::lock_guard applied(s.applied_mutex);
      s.stats.events = std::max(s.stats.events, stored.id);
    }
    s.event_cv.notify_all();
    return {stored.id, stored.id, t, false};
  }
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
  // Coalesced away, evicted or not yet applied: predicted from the worker's DCP, which a read
  // never changes.
  const LightState target = s.state_at(version);
  std::optional<ilf::Snapshot> snap;
  {
    const std::shared_lock lock(s.dcp_mutex);
    snap = s.dcp->predict(target);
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
  const std::shared_lock lock(s_->events_mutex);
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
