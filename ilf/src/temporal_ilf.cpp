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
  }
  return "invalid";
}

LightState accept_change(const LightState& change, const Scene& before, const Dcp& dcp) {
  LightState completed;
  try {
    completed = complete(validate_light_state(change, before), before);
  } catch (const UnknownLightError& e) {
    throw ChangeError(ChangeErrorCode::UnknownLight, e.field(), e.what());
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

LightTimeline::LightTimeline(Scene captured, std::size_t checkpoint_every, EventReader older)
    : captured_(std::move(captured)),
      lights_(captured_),
      every_(std::max<std::size_t>(checkpoint_every, 1)),
      older_(std::move(older)) {}

void LightTimeline::append(LightEvent event) {
  const Version end = last();
  if (event.id <= end.id || event.t_ns < end.t_ns) {
    throw ChangeError(ChangeErrorCode::Conflict, "t",
                      "event " + std::to_string(event.id) + " is not after the timeline's last (" +
                          std::to_string(end.id) + ")");
  }
  // Completed, so that merged changes orient lights as these, one by one, do (events stored
  // before tangents were recorded have none).
  event.change = complete(event.change, lights_);
  apply_light_state(lights_, event.change);
  index_.push_back({event.id, event.t_ns});
  recent_.push_back(std::move(event));
  if (index_.size() % every_ == 0) {
    checkpoints_.push_back(current_light_state(lights_));
    recent_.clear();  // from here on read back from the store
  }
}

Version LightTimeline::at(std::int64_t t_ns) const {
  const auto it = std::upper_bound(index_.begin(), index_.end(), t_ns,
                                   [](std::int64_t t, const Version& v) { return t < v.t_ns; });
  return it == index_.begin() ? Version{} : *std::prev(it);
}

std::size_t LightTimeline::position(std::int64_t id) const {
  const auto it = std::upper_bound(index_.begin(), index_.end(), id,
                                   [](std::int64_t v, const Version& e) { return v < e.id; });
  return static_cast<std::size_t>(it - index_.begin());
}

Scene LightTimeline::replay(std::size_t n, std::size_t from,
                            const std::function<void(const LightEvent&)>& visit) const {
  Scene s = captured_;
  const std::size_t c = std::min(from, n) / every_;
  if (c > 0) apply_light_state(s, checkpoints_[c - 1]);
  std::size_t pos = c * every_;
  const auto step = [&](const LightEvent& e) {
    LightEvent done{e.id, e.t_ns, complete(e.change, s)};
    apply_light_state(s, done.change);
    if (pos >= from && visit) visit(done);
    ++pos;
  };
  const std::size_t recent_from = checkpoints_.size() * every_;
  while (pos < std::min(n, recent_from)) {
    const std::int64_t after = pos == 0 ? 0 : index_[pos - 1].id;
    const std::vector<LightEvent> batch = older_(after, std::min(n, recent_from) - pos);
    if (batch.empty() || batch.front().id != index_[pos].id) {
      throw std::runtime_error("the event store lacks event " + std::to_string(index_[pos].id));
    }
    for (const LightEvent& e : batch)
      step(e);
  }
  while (pos < n)
    step(recent_[pos - recent_from]);
  return s;
}

LightState LightTimeline::state_at(std::int64_t id) const {
  const std::size_t n = position(id);
  return current_light_state(replay(n, n, {}));
}

std::vector<LightEvent> LightTimeline::events(std::int64_t after_id, std::int64_t up_to) const {
  std::vector<LightEvent> out;
  const std::size_t from = position(after_id), n = position(up_to);
  if (n <= from) return out;
  out.reserve(n - from);
  replay(n, from, [&out](const LightEvent& e) { out.push_back(e); });
  return out;
}

std::optional<SnapshotAt> SnapshotCache::find(std::int64_t version) const {
  const auto it = by_version_.find(version);
  if (it == by_version_.end()) return std::nullopt;
  return it->second;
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
