// The typed timeline: the state at any version, from checkpoints and the events after them, is
// the state applying every event one by one gives, before and after a restart.
#include <gtest/gtest.h>
#include <tilf/ilf/temporal_ilf.hpp>
#include <tilf/render/scene_loader.hpp>

#include <algorithm>
#include <nlohmann/json.hpp>

namespace tilf::ilf {
namespace {

// The events and checkpoints in memory, as SQLite keeps them for the service.
class MemoryStore final : public EventStore {
 public:
  std::vector<LightEvent> events;
  std::vector<Checkpoint> checkpoints;
  mutable std::size_t read = 0;  // events handed out by after()

  Version last() const override {
    return events.empty() ? Version{} : Version{events.back().id, events.back().t_ns};
  }
  Version at(std::int64_t t_ns) const override {
    Version v;
    for (const LightEvent& e : events) {
      if (e.t_ns <= t_ns) v = {e.id, e.t_ns};
    }
    return v;
  }
  std::vector<LightEvent> after(std::int64_t after_id, std::size_t limit) const override {
    std::vector<LightEvent> out;
    for (const LightEvent& e : events) {
      if (e.id > after_id && out.size() < limit) out.push_back(e);
    }
    read += out.size();
    return out;
  }
  std::optional<Checkpoint> checkpoint(std::int64_t id) const override {
    std::optional<Checkpoint> out;
    for (const Checkpoint& c : checkpoints) {
      if (c.version.id <= id) out = c;
    }
    return out;
  }
};

Scene timeline_lights() {
  return load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
}

// Event k: the spot moves, the rect panel turns (no tangent given: turned from its previous
// orientation), or the spot dims, in turn.
LightState timeline_change(int k, const Scene& lights) {
  LightChange c{k % 3 == 1 ? "panel1" : "spot"};
  if (k % 3 == 0) c.position = Vec3(0.1f * static_cast<float>(k) - 1.0f, 2.0f, 0.3f);
  if (k % 3 == 1) c.direction = Vec3(0.31f * static_cast<float>(k % 4), -0.93f, 0.17f);
  if (k % 3 == 2) c.intensity = 0.1f + 0.07f * static_cast<float>(k);
  return validate_light_state(LightState{{c}}, lights);
}

nlohmann::json state_json(const Scene& s) {
  return to_json(current_light_state(s));
}

TEST(LightTimeline, StateAtEveryVersionIsTheOneByOneStateFromCheckpointsAndAfterARestart) {
  const Scene captured = timeline_lights();
  MemoryStore store;
  LightTimeline live(captured, 4, store);
  std::vector<Scene> one_by_one{captured};  // the lights after each version
  std::vector<nlohmann::json> expected{state_json(captured)};
  const int n = 11;
  for (int k = 0; k < n; ++k) {
    const LightEvent e{k + 1, 10 * (k + 1), timeline_change(k, captured)};
    store.events.push_back(e);
    if (const auto c = live.append(e)) store.checkpoints.push_back(*c);
    Scene next = one_by_one.back();
    apply_light_state(next, complete(e.change, next));
    expected.push_back(state_json(next));
    one_by_one.push_back(std::move(next));
  }
  ASSERT_EQ(store.checkpoints.size(), 2u);  // after events 4 and 8
  EXPECT_THROW(live.append({n, 1000, timeline_change(0, captured)}), ChangeError);
  EXPECT_THROW(live.append({n + 1, 5, timeline_change(0, captured)}), ChangeError);

  LightTimeline restarted(captured, 4, store);
  store.read = 0;
  EXPECT_TRUE(restarted.resume().empty());
  EXPECT_EQ(store.read, 3u);  // only the events after the last checkpoint
  for (const LightTimeline* t : {&live, &restarted}) {
    EXPECT_EQ(state_json(t->lights()), expected.back());
    for (int v = 0; v <= n; ++v) {
      EXPECT_EQ(to_json(t->state_at(v)), expected[static_cast<std::size_t>(v)]) << v;
      EXPECT_EQ(t->at(10 * v + 5).id, v);
      EXPECT_EQ(t->at(10 * v).id, v);
      // The worker's catch-up from any version: one change to the end.
      Scene from = one_by_one[static_cast<std::size_t>(v)];
      apply_light_state(from, t->changes_since(v));
      EXPECT_EQ(state_json(from), expected.back()) << v;
    }
  }
}

}  // namespace
}  // namespace tilf::ilf
