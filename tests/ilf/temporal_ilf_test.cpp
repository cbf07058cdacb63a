// The typed timeline: the state at any version, from checkpoints and the events after them, is
// the state applying every event one by one gives, before and after a restart.
#include <gtest/gtest.h>
#include <tilf/ilf/temporal_ilf.hpp>
#include <tilf/render/light_json.hpp>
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
      EXPECT_EQ(state_json(t->lights_at(v)), expected[static_cast<std::size_t>(v)]) << v;
    }
  }
}

// Event k of a timeline that adds, changes and removes lights: a bulb added, dimmed, removed
// and added again elsewhere under its id, the spot removed and a second bulb added.
LightState presence_change(int k, const Scene& before) {
  const auto bulb = [](const std::string& id, float x) {
    return parse_light(nlohmann::json{
        {"id", id}, {"type", "point"}, {"position", {x, 2.0, 0.4}}, {"intensity", 4}});
  };
  LightChange c{k == 5 ? "spot" : k == 6 ? "lamp" : "bulb"};
  if (k == 0) c.added = bulb("bulb", 0.5f);
  if (k == 1 || k == 7) c.intensity = 0.2f * static_cast<float>(k);
  if (k == 2) c.direction = Vec3(0.0f, -1.0f, 0.2f);
  if (k == 3 || k == 5) c.removed = true;
  if (k == 4) c.added = bulb("bulb", -0.5f);
  if (k == 6) c.added = bulb("lamp", 0.1f);
  return validate_light_state(LightState{{c}}, before);
}

TEST(LightTimeline, AdditionsAndRemovalsAtEveryVersionFromCheckpointsAndAfterARestart) {
  const Scene captured = timeline_lights();
  MemoryStore store;
  LightTimeline live(captured, 3, store);
  std::vector<Scene> one_by_one{captured};
  for (int k = 0; k < 8; ++k) {
    const LightEvent e{k + 1, 10 * (k + 1), presence_change(k, one_by_one.back())};
    store.events.push_back(e);
    if (auto c = live.append(e)) {
      c->lights = read_light_state(to_json(c->lights));  // as stored: JSON
      store.checkpoints.push_back(*c);
    }
    Scene next = one_by_one.back();
    apply_light_state(next, complete(e.change, next));
    one_by_one.push_back(std::move(next));
  }
  ASSERT_EQ(store.checkpoints.size(), 2u);
  EXPECT_EQ(one_by_one[0].find_light("bulb"), nullptr);
  EXPECT_NE(one_by_one[1].find_light("bulb"), nullptr);
  EXPECT_EQ(one_by_one[4].find_light("bulb"), nullptr);
  EXPECT_EQ(one_by_one[5].find_light("bulb")->position.x, -0.5f);
  EXPECT_EQ(one_by_one[6].find_light("spot"), nullptr);
  LightTimeline restarted(captured, 3, store);
  restarted.resume();
  for (const LightTimeline* t : {&live, &restarted}) {
    for (int v = 0; v <= 8; ++v) {
      const Scene& expected = one_by_one[static_cast<std::size_t>(v)];
      const Scene at = t->lights_at(v);
      ASSERT_EQ(at.lights.size(), expected.lights.size()) << v;
      for (std::size_t l = 0; l < at.lights.size(); ++l) {
        EXPECT_EQ(light_to_json(at.lights[l]), light_to_json(expected.lights[l])) << v;
      }
      EXPECT_EQ(to_json(t->state_at(v)), state_json(expected)) << v;
    }
  }
  // An addition of a present id is a conflict; a change of a removed light an unknown light.
  LightChange again{"lamp"};
  again.added = *one_by_one.back().find_light("lamp");
  try {
    validate_light_state(LightState{{again}}, live.lights());
    ADD_FAILURE() << "re-added";
  } catch (const LightExistsError& e) {
    EXPECT_EQ(e.field(), "lights[0].id");
  }
  EXPECT_THROW(validate_light_state(LightState{{LightChange{"spot"}}}, live.lights()),
               UnknownLightError);
}

}  // namespace
}  // namespace tilf::ilf
