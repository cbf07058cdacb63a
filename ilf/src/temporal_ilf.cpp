#include <tilf/ilf/temporal_ilf.hpp>

#include <algorithm>

namespace tilf::ilf {

const char* change_error_code_name(ChangeErrorCode code) {
  switch (code) {
    case ChangeErrorCode::Invalid:
      return "invalid";
    case ChangeErrorCode::UnknownLight:
      return "unknown_light";
    case ChangeErrorCode::Conflict:
      return "conflict";
    case ChangeErrorCode::Limit:
      return "limit";
  }
  return "invalid";
}

LightState accept_change(const LightState& change, const Scene& before, const Dcp& dcp) {
  LightState completed;
  try {
    completed = complete(validate_light_state(change, before), before);
  } catch (const UnknownLightError& e) {
    throw ChangeError(ChangeErrorCode::UnknownLight, e.field(), e.what());
  } catch (const LightExistsError& e) {
    throw ChangeError(ChangeErrorCode::Conflict, e.field(), e.what());
  } catch (const SceneError& e) {
    throw ChangeError(ChangeErrorCode::Invalid, e.field(), e.what());
  }
  Scene next = before;
  apply_light_state(next, completed);
  try {
    dcp.validate(next, completed);
  } catch (const DcpError& e) {
    throw ChangeError(ChangeErrorCode::Invalid, e.field(), e.what());
  }
  return completed;
}

LightTimeline::LightTimeline(Scene at_capture, std::size_t checkpoint_every,
                             const EventStore& store)
    : at_capture_(std::move(at_capture)),
      lights_(at_capture_),
      checkpoint_lights_(at_capture_),
      every_(std::max<std::size_t>(checkpoint_every, 1)),
      store_(store) {}

std::vector<Checkpoint> LightTimeline::resume() {
  if (std::optional<Checkpoint> c = store_.checkpoint(store_.last().id)) {
    checkpoint_ = std::move(*c);
    composed_ = checkpoint_.lights;
    checkpoint_lights_ = at_capture_;
    apply_light_state(checkpoint_lights_, checkpoint_.lights);
    lights_ = checkpoint_lights_;
    last_ = checkpoint_.version;
  }
  std::vector<Checkpoint> taken;
  for (;;) {
    std::vector<LightEvent> batch = store_.after(last_.id, 4096);
    if (batch.empty()) return taken;
    for (LightEvent& e : batch) {
      if (std::optional<Checkpoint> c = append(std::move(e))) taken.push_back(std::move(*c));
    }
  }
}

std::optional<Checkpoint> LightTimeline::append(LightEvent event) {
  if (event.id <= last_.id || event.t_ns < last_.t_ns) {
    throw ChangeError(ChangeErrorCode::Conflict, "t",
                      "event " + std::to_string(event.id) + " is not after the timeline's last (" +
                          std::to_string(last_.id) + ")");
  }
  // Completed, so that composed changes orient lights as these, one by one, do (events stored
  // before tangents were recorded have none).
  event.change = complete(event.change, lights_);
  apply_light_state(lights_, event.change);
  composed_ = compose(composed_, event.change);
  last_ = {event.id, event.t_ns};
  recent_.push_back(std::move(event));
  if (recent_.size() < every_) return std::nullopt;
  checkpoint_ = {last_, composed_};
  checkpoint_lights_ = lights_;
  recent_.clear();
  return checkpoint_;
}

Version LightTimeline::at(std::int64_t t_ns) const {
  if (t_ns >= last_.t_ns) return last_;
  if (!recent_.empty() && t_ns >= recent_.front().t_ns) {
    const auto it =
        std::upper_bound(recent_.begin(), recent_.end(), t_ns,
                         [](std::int64_t t, const LightEvent& e) { return t < e.t_ns; });
    return {std::prev(it)->id, std::prev(it)->t_ns};
  }
  if (checkpoint_.version.id > 0 && t_ns >= checkpoint_.version.t_ns) return checkpoint_.version;
  // Stored events the service has not published yet lie after last_, so at t_ns < last_.t_ns
  // the store answers with a published one.
  return store_.at(t_ns);
}

LightState LightTimeline::state_at(std::int64_t id) const {
  return current_light_state(lights_at(id));
}

Scene LightTimeline::lights_at(std::int64_t id) const {
  if (id >= last_.id) return lights_;
  Scene s = at_capture_;
  if (id >= checkpoint_.version.id) {
    s = checkpoint_lights_;
    for (auto it = recent_.begin(); it != recent_.end() && it->id <= id; ++it)
      apply_light_state(s, it->change);
    return s;
  }
  // Before the newest checkpoint: from the one before it in the store, and its events.
  const Checkpoint c = store_.checkpoint(id).value_or(Checkpoint{});
  apply_light_state(s, c.lights);
  for (std::int64_t after = c.version.id; after < id;) {
    const std::vector<LightEvent> batch =
        store_.after(after, static_cast<std::size_t>(std::min<std::int64_t>(id - after, 4096)));
    if (batch.empty())
      throw std::runtime_error("the event store lacks event " + std::to_string(id));
    for (const LightEvent& e : batch) {
      if (e.id > id) break;
      apply_light_state(s, complete(e.change, s));
      after = e.id;
    }
    if (batch.back().id > id) break;
  }
  return s;
}

std::optional<SnapshotAt> SnapshotCache::find(std::int64_t version) const {
  const auto it = by_version_.find(version);
  if (it == by_version_.end()) return std::nullopt;
  return it->second;
}

std::size_t SnapshotCache::bytes() const {
  std::size_t sum = 0;
  for (const auto& [version, at] : by_version_)
    sum += at.snapshot.memory_bytes();
  return sum;
}

void SnapshotCache::put(const SnapshotAt& snapshot) {
  if (!by_version_.emplace(snapshot.version, snapshot).second || snapshot.version == 0) return;
  order_.push_back(snapshot.version);
  while (order_.size() > capacity_) {
    by_version_.erase(order_.front());
    order_.pop_front();
  }
}

}  // namespace tilf::ilf
