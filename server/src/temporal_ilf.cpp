#include <spdlog/spdlog.h>
#include <tilf/render/json_reader.hpp>
#include <tilf/server/heap.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <functional>
#include <limits>
#include <map>
#include <shared_mutex>
#include <thread>

namespace tilf::server {
namespace {

// The posted state with each completed tangent written beside its direction (the rest as
// posted): a replay merges stored changes as exactly as the worker does.
void with_tangents(nlohmann::json& state, const LightState& change) {
  auto& lights = state["lights"];
  for (std::size_t i = 0; i < change.lights.size() && i < lights.size(); ++i) {
    if (const auto& t = change.lights[i].tangent; t && !lights[i].contains("tangent"))
      lights[i]["tangent"] = {t->x, t->y, t->z};
  }
}

// Every field a light state shows (a tangent only for a rect) is the same.
bool same_lights(const Scene& a, const Scene& b) {
  return std::equal(a.lights.begin(), a.lights.end(), b.lights.begin(), b.lights.end(),
                    [](const Light& x, const Light& y) {
                      return x.id == y.id && x.position == y.position &&
                             x.direction == y.direction && x.intensity == y.intensity &&
                             x.color == y.color && x.on == y.on &&
                             (x.type != LightType::Rect || x.tangent == y.tangent);
                    });
}

// A change's t may not be so far ahead of the clock that it would hold back every later change.
void check_skew(std::int64_t t_ns, double max_future_skew) {
  const double ahead = static_cast<double>(t_ns - wall_clock_ns()) * 1e-9;
  if (ahead > max_future_skew) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "t is %.3f s past the server clock; at most %g s ahead is accepted", ahead,
                  max_future_skew);
    throw ChangeError(ChangeErrorCode::Invalid, "t", buf);
  }
}

// A stored event's JSON as the typed change it was accepted as: {"add": light}, {"remove": id}
// or a light state, read with the readers that accepted it.
LightState stored_change(const nlohmann::json& state) {
  if (state.is_object() && state.size() == 1 && state.contains("add")) {
    LightChange add;
    add.added = parse_light(state.at("add"), "add");
    add.id = add.added->id;
    return validate_light_values(LightState{{add}});
  }
  if (state.is_object() && state.size() == 1 && state.contains("remove")) {
    LightChange remove;
    remove.id = json_reader::read_string(state.at("remove"), "remove");
    remove.removed = true;
    return LightState{{remove}};
  }
  return validate_light_values(read_light_state(state));
}

// Stored events as typed changes, with the values they were accepted with: a stored event that
// does not fit is an error, never dropped (one naming a light the ILF does not have is refused
// where the timeline applies it).
std::vector<ilf::LightEvent> read_stored(const Timeline& store, std::int64_t after_id,
                                         std::size_t limit) {
  std::vector<ilf::LightEvent> out;
  for (const TimelineEvent& e : store.after(after_id, limit)) {
    try {
      out.push_back({e.id, e.t_ns, stored_change(e.state)});
    } catch (const SceneError& err) {
      throw TimelineError("timeline " + store.name() + ": stored event " + std::to_string(e.id) +
                          " does not fit this ILF's lights: " + err.what());
    }
  }
  return out;
}

}  // namespace

// The durable timeline as the typed core reads it (not file-local: TemporalIlf::State holds
// one).
class StoredEvents final : public ilf::EventStore {
 public:
  explicit StoredEvents(Timeline& store) : store_(store) {}
  ilf::Version last() const override {
    const Timeline::Stamp s = store_.last();
    return {s.id, s.t_ns};
  }
  ilf::Version at(std::int64_t t_ns) const override {
    const Timeline::Stamp s = store_.latest_at(t_ns);
    return {s.id, s.t_ns};
  }
  std::vector<ilf::LightEvent> after(std::int64_t after_id, std::size_t limit) const override {
    return read_stored(store_, after_id, limit);
  }
  std::optional<ilf::Checkpoint> checkpoint(std::int64_t id) const override {
    const auto stored = store_.checkpoint(id);
    if (!stored) return std::nullopt;
    try {
      // Written by save() from validated changes: read back exactly, not normalised again.
      return ilf::Checkpoint{{stored->first.id, stored->first.t_ns},
                             read_light_state(stored->second)};
    } catch (const SceneError& err) {
      throw TimelineError("timeline " + store_.name() + ": checkpoint " +
                          std::to_string(stored->first.id) + " is unreadable: " + err.what());
    }
  }
  // A failed write loses only a shortcut: reads fall back to the checkpoint before it.
  void save(const std::vector<ilf::Checkpoint>& checkpoints) const {
    for (const ilf::Checkpoint& c : checkpoints) {
      try {
        store_.put_checkpoint({c.version.id, c.version.t_ns}, to_json(c.lights));
      } catch (const TimelineError& e) {
        spdlog::warn("checkpoint after event {} not stored: {}", c.version.id, e.what());
      }
    }
  }

 private:
  Timeline& store_;
};

namespace {

// A body's "t" (seconds since the Unix epoch, in [0, kMaxTimeSeconds]) as ns, taken out of it.
std::optional<std::int64_t> take_time(nlohmann::json& body) {
  const auto it = body.find("t");
  if (it == body.end()) return std::nullopt;
  const double t = json_reader::read_double(*it, "t", {0.0, false, kMaxTimeSeconds, false});
  body.erase(it);
  return static_cast<std::int64_t>(std::llround(t * 1e9));
}

// An added light's id ends up in a URL path and a Location header.
void check_new_id(const std::string& id) {
  const bool ok = !id.empty() && id.size() <= 64 && std::all_of(id.begin(), id.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.';
  });
  if (!ok) json_reader::fail("id", "a new light's id is 1 to 64 of A-Z a-z 0-9 _ - .");
}

}  // namespace

Change parse_change(const nlohmann::json& body) {
  if (!body.is_object()) {
    throw ChangeError(ChangeErrorCode::Invalid, "",
                      "a change must be a JSON object {\"lights\": [...]}");
  }
  Change change;
  change.posted = body;
  try {
    change.t_ns = take_time(change.posted);
    change.lights = read_light_state(change.posted);
  } catch (const FieldError& e) {
    throw ChangeError(ChangeErrorCode::Invalid, e.field(), e.what());
  }
  for (std::size_t i = 0; i < change.lights.lights.size(); ++i) {
    const LightChange& c = change.lights.lights[i];
    if (c.added || c.removed) {
      throw ChangeError(
          ChangeErrorCode::Invalid,
          json_reader::field_key(json_reader::field_index("lights", i), c.added ? "add" : "remove"),
          "lights are added with POST /v1/lights and removed with DELETE "
          "/v1/lights/{id}");
    }
  }
  return change;
}

Change parse_light_addition(const nlohmann::json& body) {
  if (!body.is_object())
    throw ChangeError(ChangeErrorCode::Invalid, "", "a light must be a JSON object");
  Change change;
  try {
    nlohmann::json definition = body;
    change.t_ns = take_time(definition);
    LightChange add;
    add.added = parse_light(definition);
    add.id = add.added->id;
    check_new_id(add.id);
    change.lights.lights.push_back(std::move(add));
    change.posted = {{"add", std::move(definition)}};
  } catch (const FieldError& e) {
    throw ChangeError(ChangeErrorCode::Invalid, e.field(), e.what());
  }
  return change;
}

Change light_removal(const std::string& id, std::optional<std::int64_t> t_ns) {
  LightChange remove;
  remove.id = id;
  remove.removed = true;
  return {LightState{{remove}}, t_ns, {{"remove", id}}};
}

// The DCP and the thread that applies the timeline to it. A run holds the DCP exclusively;
// predictions for reads at past times share it, so a read never rewinds it nor waits for
// another read.
class DcpWorker {
 public:
  // The timeline's end after version `applied` and its lights; nullopt: stop.
  using Next = std::function<std::optional<std::pair<ilf::Version, Scene>>(std::int64_t)>;
  using Publish = std::function<void(const ilf::Version&, const ilf::Snapshot&,
                                     const ilf::DcpResult&, std::int64_t applied_before)>;

  explicit DcpWorker(std::unique_ptr<ilf::Dcp> dcp) : dcp_(std::move(dcp)) {}
  ~DcpWorker() { join(); }
  DcpWorker(const DcpWorker&) = delete;
  DcpWorker& operator=(const DcpWorker&) = delete;

  const ilf::Dcp& dcp() const { return *dcp_; }  // its const parts only: no lock needed

  void start(Next next, Publish publish) {
    thread_ = std::thread([this, next = std::move(next), publish = std::move(publish)] {
      for (std::int64_t applied = 0;;) {
        const auto work = next(applied);
        if (!work) return;
        const auto [result, snapshot] = apply(work->first.id, work->second);
        publish(work->first, snapshot, result, applied);
        applied = work->first.id;
      }
    });
  }
  void join() {
    if (thread_.joinable()) thread_.join();
  }

  ilf::Snapshot predict(const Scene& lights) const {
    const std::shared_lock lock(mutex_);
    return dcp_->predict_lights(lights);
  }

 private:
  std::pair<ilf::DcpResult, ilf::Snapshot> apply(std::int64_t version, const Scene& lights) {
    const std::lock_guard lock(mutex_);
    ilf::DcpResult r;
    try {
      r = dcp_->apply_lights(lights);
    } catch (const std::exception& e) {
      // Validated on acceptance, so this is a bug; the version keeps its predecessor's light.
      spdlog::error("DCP could not apply events up to {}: {}", version, e.what());
    }
    return {r, dcp_->snapshot()};
  }

  std::unique_ptr<ilf::Dcp> dcp_;
  mutable std::shared_mutex mutex_;
  std::thread thread_;
};

struct TemporalIlf::State {
  State(const Scene& room_, std::shared_ptr<const ilf::Ilf> ilf_, const LightState& capture_state,
        Timeline& store_, const TemporalIlfOptions& options_)
      : options(options_),
        room(room_),
        ilf(std::move(ilf_)),
        worker(std::make_unique<ilf::Dcp>(ilf, room, capture_state, options.dcp)),
        store(store_),
        stored(store_),
        timeline(worker.dcp().lights_scene(), options.checkpoint_every, stored),
        latest{0, 0, worker.dcp().snapshot()},
        cache(options.snapshot_cache) {
    cache.put(latest);  // the capture is always at hand (never evicted)
  }

  TemporalIlfOptions options;
  Scene room;
  std::shared_ptr<const ilf::Ilf> ilf;
  DcpWorker worker;  // started once the timeline is resumed
  Timeline& store;
  StoredEvents stored;  // the store as the core reads it

  // post_mutex serialises posts and guards what a new change is validated against: pending,
  // the lights after every staged event (stored or on its way to disk), its time, and the
  // store's failure count it is valid for.
  std::mutex post_mutex;
  Scene pending;
  std::int64_t pending_t = 0;
  std::uint64_t basis = 0;

  // mutex guards the rest; `changed` signals events published, a version applied or stop.
  // The timeline moves only once an event is on disk, in ticket order; inflight holds the
  // staged events until then.
  struct Inflight {
    std::int64_t t_ns = 0;
    LightState change;
    std::optional<std::int64_t> id;  // set once committed
  };
  mutable std::shared_mutex mutex;
  mutable std::condition_variable_any changed;
  ilf::LightTimeline timeline;
  std::map<std::uint64_t, Inflight> inflight;  // by ticket
  std::vector<ilf::Checkpoint> unsaved;        // taken by drain(), not yet stored
  SnapshotAt latest;
  ilf::SnapshotCache cache;
  TemporalStats stats;
  std::int64_t resumed = 0;  // the timeline's end once resumed: ready() when applied
  bool stop = false;
  std::atomic<std::size_t> added{0};  // lights added by post() since start

  // The bounds on lights added (options.max_lights, max_added_lights); returns how many the
  // change adds (post_mutex held).
  std::size_t check_light_limits(const LightState& change, const Scene& next) const {
    const auto additions = static_cast<std::size_t>(
        std::count_if(change.lights.begin(), change.lights.end(),
                      [](const LightChange& c) { return c.added.has_value(); }));
    if (additions == 0) return 0;
    char buf[200];
    if (next.lights.size() > options.max_lights) {
      std::snprintf(buf, sizeof buf, "at most %zu lights at once (--max-lights); remove one first",
                    options.max_lights);
      throw ChangeError(ChangeErrorCode::Limit, "", buf);
    }
    if (added + additions > options.max_added_lights) {
      std::snprintf(buf, sizeof buf,
                    "at most %zu lights added while the service runs (--max-added-lights): each "
                    "keeps its light response in memory",
                    options.max_added_lights);
      throw ChangeError(ChangeErrorCode::Limit, "", buf);
    }
    return additions;
  }

  // A shared store (replicas on one database): every event, this process's own included,
  // enters the timeline through follow(), in the store's id order; ingest_mutex serialises it.
  // The follower thread reads what other replicas append.
  std::mutex ingest_mutex;
  std::thread follower;
  static constexpr std::size_t kFollowBatch = 1024;

  void resume() {
    try {
      stored.save(timeline.resume());
    } catch (const SceneError& e) {
      throw TimelineError("timeline " + store.name() +
                          ": a stored event does not fit this ILF's lights: " + e.what());
    }
    stats.events = timeline.last().id;
    resumed = timeline.last().id;
    pending = timeline.lights();
    pending_t = timeline.last().t_ns;
    basis = store.failures();
  }

  // Reads the store's events after the timeline's end and appends them, until the timeline
  // holds target or the store has no more. TimelineError when the store cannot be read.
  void follow(std::int64_t target = std::numeric_limits<std::int64_t>::max()) {
    std::vector<ilf::Checkpoint> taken;
    {
      const std::lock_guard ingest(ingest_mutex);  // the timeline's end moves only in here
      while (true) {
        const std::int64_t end = end_id();
        if (end >= target || ingest_after(end, taken) < kFollowBatch) break;
      }
    }
    stored.save(taken);
  }

  std::int64_t end_id() const {
    const std::shared_lock lock(mutex);
    return timeline.last().id;
  }

  // Appends the store's next events after end; returns how many (ingest_mutex held).
  std::size_t ingest_after(std::int64_t end, std::vector<ilf::Checkpoint>& taken) {
    const std::vector<ilf::LightEvent> events = stored.after(end, kFollowBatch);
    {
      const std::unique_lock lock(mutex);
      for (const ilf::LightEvent& e : events)
        if (auto c = timeline.append(e)) taken.push_back(std::move(*c));
      stats.events = timeline.last().id;
    }
    changed.notify_all();
    return events.size();
  }

  // Shared store: what other replicas committed (as announced) is read first, so that a change
  // is validated against it; with none of this process's own events on their way, pending
  // restarts from the timeline (post_mutex held). A commit not yet announced is concurrent with
  // this post: either order is one the clients could have seen.
  void follow_before_post() {
    using namespace std::chrono_literals;
    if (store.wait_appended(end_id(), 0ms)) follow();
    const std::shared_lock lock(mutex);
    if (!inflight.empty()) return;
    pending = timeline.lights();
    pending_t = timeline.last().t_ns;
  }

  // Wakes on the store's announcements, and reads by id every second besides, so that a
  // notification lost costs at most that second.
  void follow_loop() {
    using namespace std::chrono_literals;
    bool warned = false;
    for (int idle = 0;;) {
      {
        const std::shared_lock lock(mutex);
        if (stop) return;
      }
      if (!store.wait_appended(end_id(), 200ms) && ++idle < 5) continue;
      idle = 0;
      try {
        follow();
        warned = false;
      } catch (const std::exception& e) {
        if (!warned) spdlog::warn("following the timeline: {}", e.what());
        warned = true;
        std::this_thread::sleep_for(250ms);
      }
    }
  }

  // Publishes the committed events at the front of inflight (mutex held).
  void drain() {
    while (!inflight.empty() && inflight.begin()->second.id) {
      Inflight& e = inflight.begin()->second;
      if (auto c = timeline.append({*e.id, e.t_ns, std::move(e.change)}))
        unsaved.push_back(std::move(*c));
      stats.events = std::max(stats.events, *e.id);
      inflight.erase(inflight.begin());
    }
  }

  // After a failed commit pending may hold changes that were never stored: once every post
  // staged before the failure has settled, validate against what is durable again
  // (post_mutex held).
  void rebase_after_failure() {
    const std::uint64_t failures = store.failures();
    if (failures == basis) return;
    std::unique_lock lock(mutex);
    changed.wait(lock, [&] { return inflight.empty(); });
    pending = timeline.lights();
    pending_t = timeline.last().t_ns;
    basis = failures;
  }

  // A change that changes nothing takes no event. If a change still on its way to disk set
  // these values, answers once it is stored; nullopt: it failed, validate again.
  std::optional<Accepted> unchanged(const LightState& change, std::unique_lock<std::mutex>& post) {
    std::unique_lock lock(mutex);
    Scene after = timeline.lights();
    apply_light_state(after, change);
    if (same_lights(after, timeline.lights()) || inflight.empty()) {
      const ilf::Version last = timeline.last();
      return Accepted{last.id, last.id, last.t_ns, true};
    }
    const std::uint64_t newest = inflight.rbegin()->first;
    post.unlock();
    changed.wait(lock, [&] { return inflight.empty() || inflight.begin()->first > newest; });
    return std::nullopt;
  }

  // Waits until the staged event is durable and published in ticket order; returns it.
  TimelineEvent commit(std::uint64_t ticket) {
    TimelineEvent event;
    try {
      event = store.commit(ticket);  // durable from here on
    } catch (const TimelineError&) {
      {
        const std::unique_lock lock(mutex);
        inflight.erase(ticket);  // every later event of this basis fails too
        drain();
      }
      changed.notify_all();
      throw;
    }
    if (store.shared()) return commit_shared(ticket, std::move(event));
    // Readers see events in ticket order: publish this one and any committed before it, or
    // wait until the posts before it have published theirs (and so this one).
    std::unique_lock lock(mutex);
    inflight.at(ticket).id = event.id;
    drain();
    changed.notify_all();
    changed.wait(lock, [&] { return !inflight.contains(ticket); });
    std::vector<ilf::Checkpoint> taken;
    taken.swap(unsaved);
    lock.unlock();
    stored.save(taken);  // outside the lock: its own sync
    return event;
  }

  // This process's own event when it comes next on the timeline: appended as validated, without
  // a read (its stored record replays to the same lights). False when another replica's events
  // come before it.
  bool append_own(std::uint64_t ticket, const TimelineEvent& event) {
    std::vector<ilf::Checkpoint> taken;
    {
      const std::lock_guard ingest(ingest_mutex);
      const std::unique_lock lock(mutex);
      if (timeline.last().id >= event.id) return true;  // read back with another already
      if (timeline.last().id != event.id - 1) return false;
      if (auto c = timeline.append({event.id, event.t_ns, inflight.at(ticket).change}))
        taken.push_back(std::move(*c));
      stats.events = event.id;
    }
    changed.notify_all();
    stored.save(taken);
    return true;
  }

  // Durable: published once read back in the store's order (with the events of other replicas
  // before it). A read that fails now leaves it to the follower; the change is stored either way.
  TimelineEvent commit_shared(std::uint64_t ticket, TimelineEvent event) {
    try {
      if (!append_own(ticket, event)) follow(event.id);
    } catch (const TimelineError& e) {
      spdlog::warn("event {} is stored, not yet read back: {}", event.id, e.what());
    }
    {
      const std::unique_lock lock(mutex);
      inflight.erase(ticket);
    }
    changed.notify_all();
    return event;
  }

  // The worker's work: the lights after every event since its last run, at once (DCP compares
  // them with its own, so a burst costs one run of only the lights that differ).
  std::optional<std::pair<ilf::Version, Scene>> next_change(std::int64_t applied) {
    std::shared_lock lock(mutex);
    changed.wait(lock, [&] { return stop || timeline.last().id > applied; });
    if (stop) return std::nullopt;
    return std::pair{timeline.last(), timeline.lights()};
  }

  void publish(const ilf::Version& v, const ilf::Snapshot& snapshot, const ilf::DcpResult& r,
               std::int64_t applied_before) {
    {
      const std::unique_lock lock(mutex);
      latest = SnapshotAt{v.id, v.t_ns, snapshot};
      cache.put(latest);
      stats.applied_version = v.id;
      ++stats.dcp_runs;
      stats.coalesced += static_cast<std::uint64_t>(v.id - applied_before - 1);  // ids: 1, 2, …
      stats.rays += r.rays;
      stats.last_dcp_seconds = r.seconds;
    }
    changed.notify_all();
  }
};

TemporalIlf::TemporalIlf(const Scene& room, std::shared_ptr<const ilf::Ilf> ilf,
                         const LightState& capture_state, Timeline& timeline,
                         const TemporalIlfOptions& options)
    : timeline_(timeline),
      s_(std::make_unique<State>(room, std::move(ilf), capture_state, timeline, options)) {
  State& s = *s_;
  s.resume();
  release_free_memory();  // the DCP precompute's temporaries
  s.worker.start([&s](std::int64_t applied) { return s.next_change(applied); },
                 [&s](const ilf::Version& v, const ilf::Snapshot& snapshot, const ilf::DcpResult& r,
                      std::int64_t before) { s.publish(v, snapshot, r, before); });
  if (timeline.shared()) s.follower = std::thread([&s] { s.follow_loop(); });
}

TemporalIlf::~TemporalIlf() {
  {
    const std::unique_lock lock(s_->mutex);
    s_->stop = true;
  }
  s_->changed.notify_all();
  if (s_->follower.joinable()) s_->follower.join();
  s_->worker.join();
}

Accepted TemporalIlf::post(const Change& posted, const std::string& source) {
  State& s = *s_;
  if (posted.t_ns) check_skew(*posted.t_ns, s.options.max_future_skew);
  for (;;) {
    std::unique_lock lock(s.post_mutex);
    if (s.store.shared()) s.follow_before_post();
    s.rebase_after_failure();
    const LightState change = ilf::accept_change(posted.lights, s.pending, s.worker.dcp());
    Scene next = s.pending;
    apply_light_state(next, change);
    if (posted.t_ns && *posted.t_ns < s.pending_t) {
      throw ChangeError(ChangeErrorCode::Conflict, "t",
                        "t is before the timeline's last event (" +
                            std::to_string(static_cast<double>(s.pending_t) * 1e-9) + " s)");
    }
    if (same_lights(next, s.pending)) {
      if (const std::optional<Accepted> a = s.unchanged(change, lock)) return *a;
      continue;
    }
    const std::size_t additions = s.check_light_limits(change, next);
    const std::int64_t t = posted.t_ns.value_or(std::max(wall_clock_ns(), s.pending_t));
    nlohmann::json record = posted.posted.is_null() ? to_json(posted.lights) : posted.posted;
    if (record.contains("lights")) with_tangents(record, change);
    // The event's place in the order is fixed here; the disk sync happens outside the lock, so
    // concurrent posts share one commit. A stage refused (a commit failed meanwhile) changes
    // nothing.
    const std::uint64_t ticket = s.store.stage(t, source, record, s.basis);
    {
      const std::unique_lock durable(s.mutex);
      s.inflight.emplace(ticket, State::Inflight{t, change, std::nullopt});
    }
    s.pending = std::move(next);
    s.pending_t = t;
    s.added += additions;  // taken here, so that concurrent additions count each other
    lock.unlock();
    TimelineEvent stored;
    try {
      stored = s.commit(ticket);
    } catch (const TimelineError&) {
      s.added -= additions;  // never stored
      throw;
    }
    return {stored.id, stored.id, stored.t_ns, false};
  }
}

SnapshotAt TemporalIlf::at(std::int64_t t_ns) {
  State& s = *s_;
  ilf::Version version;
  Scene target;
  {
    const std::shared_lock lock(s.mutex);
    version = s.timeline.at(t_ns);
    if (std::optional<SnapshotAt> hit = s.cache.find(version.id)) return *std::move(hit);
    target = s.timeline.lights_at(version.id);
  }
  // Coalesced away, evicted or not yet applied: predicted from the worker's DCP, which a read
  // never changes.
  const SnapshotAt out{version.id, version.t_ns, s.worker.predict(target)};
  const std::unique_lock lock(s.mutex);
  s.cache.put(out);
  ++s.stats.recomputed;
  return out;
}

ilf::Version TemporalIlf::last_event() const {
  const std::shared_lock lock(s_->mutex);
  return s_->timeline.last();
}

SnapshotAt TemporalIlf::latest() const {
  const std::shared_lock lock(s_->mutex);
  return s_->latest;
}

bool TemporalIlf::wait_applied(std::int64_t version, std::chrono::milliseconds timeout) const {
  std::shared_lock lock(s_->mutex);
  return s_->changed.wait_for(lock, timeout, [&] {
    return s_->stop || s_->latest.version >= version;
  }) && s_->latest.version >= version;
}

std::int64_t TemporalIlf::wait_event(std::int64_t after_id,
                                     std::chrono::milliseconds timeout) const {
  std::shared_lock lock(s_->mutex);
  s_->changed.wait_for(lock, timeout,
                       [&] { return s_->stop || s_->timeline.last().id > after_id; });
  return s_->timeline.last().id;
}

bool TemporalIlf::ready() const {
  const std::shared_lock lock(s_->mutex);
  return s_->latest.version >= s_->resumed;
}

LightState TemporalIlf::lights() const {
  const std::shared_lock lock(s_->mutex);
  return current_light_state(s_->timeline.lights());
}

std::optional<Light> TemporalIlf::light(const std::string& id) const {
  const std::shared_lock lock(s_->mutex);
  const Light* l = s_->timeline.lights().find_light(id);
  return l != nullptr ? std::optional<Light>(*l) : std::nullopt;
}

LightState TemporalIlf::lights_at_capture() const {
  return current_light_state(s_->timeline.at_capture());  // never changes
}

const ilf::Ilf& TemporalIlf::ilf() const {
  return *s_->ilf;
}
const Scene& TemporalIlf::room() const {
  return s_->room;
}
TemporalStats TemporalIlf::stats() const {
  const std::shared_lock lock(s_->mutex);
  TemporalStats out = s_->stats;
  out.snapshot_cache_bytes = s_->cache.bytes();
  return out;
}
const ilf::DcpPrecomputeReport& TemporalIlf::precompute_report() const {
  return s_->worker.dcp().precompute_report();
}

}  // namespace tilf::server
