#include <cctype>
#include <filesystem>
#include <fstream>
#include <functional>
#include <limits>
#include <string>

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>
#include "test_support.hpp"

#include <tilf/render/light_state.hpp>
#include <tilf/render/rng.hpp>
#include <tilf/render/scene_loader.hpp>

namespace tilf {
namespace {

using test::expect_vec;

using nlohmann::json;

// The studio has three lights of two types: panel1, panel2 (rect) and spot.
Scene studio() {
  return load_scene(std::filesystem::path(TILF_SOURCE_DIR) / "deploy/scenes/studio/scene.json");
}

// Field-by-field equality of two lights.
void expect_same_light(const Light& a, const Light& b) {
  SCOPED_TRACE(a.id);
  EXPECT_EQ(a.id, b.id);
  EXPECT_EQ(a.type, b.type);
  EXPECT_EQ(a.position, b.position);
  EXPECT_EQ(a.direction, b.direction);
  EXPECT_EQ(a.tangent, b.tangent);
  EXPECT_EQ(a.emission, b.emission);
  EXPECT_EQ(a.radius, b.radius);
  EXPECT_EQ(a.cone_angle, b.cone_angle);
  EXPECT_EQ(a.falloff, b.falloff);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.two_sided, b.two_sided);
  EXPECT_EQ(a.intensity, b.intensity);
  EXPECT_EQ(a.color, b.color);
  EXPECT_EQ(a.on, b.on);
}

TEST(LightState, ParsesEveryFieldAndNormalisesDirections) {
  const Scene scene = studio();
  const LightState state = parse_light_state(json::parse(R"({"lights": [
      {"id": "spot", "position": [1, 2.5, 0.5], "direction": [0, 0, -3], "intensity": 0.5,
       "color": [1, 0.9, 0.8], "on": false},
      {"id": "panel2", "intensity": 2}
    ]})"),
                                             scene);
  ASSERT_EQ(state.lights.size(), 2u);
  const LightChange& spot = state.lights[0];
  EXPECT_EQ(spot.id, "spot");
  ASSERT_TRUE(spot.position && spot.direction && spot.intensity && spot.color && spot.on);
  expect_vec(*spot.position, Vec3(1, 2.5f, 0.5f), 1e-6f);
  expect_vec(*spot.direction, Vec3(0, 0, -1), 1e-6f);
  EXPECT_FLOAT_EQ(*spot.intensity, 0.5f);
  expect_vec(*spot.color, Rgb(1, 0.9f, 0.8f), 1e-6f);
  EXPECT_FALSE(*spot.on);
  const LightChange& panel = state.lights[1];
  EXPECT_EQ(panel.id, "panel2");
  EXPECT_FALSE(panel.position || panel.direction || panel.color || panel.on);
  ASSERT_TRUE(panel.intensity);
  EXPECT_FLOAT_EQ(*panel.intensity, 2.0f);
}

TEST(LightState, EmptyStateIsValid) {
  EXPECT_TRUE(parse_light_state(json::parse(R"({"lights": []})"), studio()).lights.empty());
}

struct BadState {
  const char* what;
  std::string text;
  std::string field;
  std::string message;  // substring of SceneError::message()
};

class RejectedState : public testing::TestWithParam<BadState> {};

TEST_P(RejectedState, NamesTheFieldAndTheLight) {
  const BadState& c = GetParam();
  const Scene scene = studio();
  try {
    parse_light_state(json::parse(c.text), scene);
    FAIL() << "accepted: " << c.text;
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), c.field) << e.what();
    EXPECT_NE(e.message().find(c.message), std::string::npos) << e.what();
  }
}

const BadState kBadStates[] = {
    {"unknown id", R"({"lights": [{"id": "lamp", "intensity": 1}]})", "lights[0].id",
     "unknown light id 'lamp'"},
    {"unknown id after a good one", R"({"lights": [{"id": "spot"}, {"id": "Spot"}]})",
     "lights[1].id", "unknown light id 'Spot'"},
    {"missing id", R"({"lights": [{"intensity": 1}]})", "lights[0].id", "required"},
    {"id not a string", R"({"lights": [{"id": 3}]})", "lights[0].id", "string"},
    {"same light twice", R"({"lights": [{"id": "spot"}, {"id": "panel1"}, {"id": "spot"}]})",
     "lights[2].id", "light 'spot' appears twice"},
    {"zero direction", R"({"lights": [{"id": "spot", "direction": [0, 0, 0]}]})",
     "lights[0].direction", "light 'spot': direction has zero length"},
    {"direction of two numbers", R"({"lights": [{"id": "spot", "direction": [0, 1]}]})",
     "lights[0].direction", "light 'spot': "},
    {"negative intensity", R"({"lights": [{"id": "panel1", "intensity": -0.5}]})",
     "lights[0].intensity", "light 'panel1': must be in [0, 1e+06] (got -0.5)"},
    {"intensity as string", R"({"lights": [{"id": "panel1", "intensity": "high"}]})",
     "lights[0].intensity", "must be a number"},
    {"huge intensity", R"({"lights": [{"id": "panel1", "intensity": 1e300}]})",
     "lights[0].intensity", "range"},
    // Finite in float, but infinite once multiplied by the emission: frames went dark.
    {"float-max intensity", R"({"lights": [{"id": "panel1", "intensity": 3.4e38}]})",
     "lights[0].intensity", "light 'panel1': must be in [0, 1e+06]"},
    {"intensity just above its bound", R"({"lights": [{"id": "spot", "intensity": 1000001}]})",
     "lights[0].intensity", "must be in [0, 1e+06]"},
    {"float-max grey colour", R"({"lights": [{"id": "spot", "color": 3.4e38}]})", "lights[0].color",
     "light 'spot': must be in [0, 1000]"},
    {"float-max colour channel", R"({"lights": [{"id": "spot", "color": [1, 1, 3.4e38]}]})",
     "lights[0].color[2]", "must be in [0, 1000]"},
    {"colour just above its bound", R"({"lights": [{"id": "spot", "color": [1000.5, 1, 1]}]})",
     "lights[0].color[0]", "must be in [0, 1000]"},
    {"negative zero direction", R"({"lights": [{"id": "spot", "direction": [0, -0.0, 0]}]})",
     "lights[0].direction", "zero length"},
    {"negative colour", R"({"lights": [{"id": "spot"}, {"id": "panel2", "color": [1, -1, 1]}]})",
     "lights[1].color[1]", "light 'panel2': must be in [0, 1000] (got -1)"},
    {"position as object", R"({"lights": [{"id": "spot", "position": {"x": 1}}]})",
     "lights[0].position", "3 numbers"},
    {"on as number", R"({"lights": [{"id": "spot", "on": 1}]})", "lights[0].on",
     "light 'spot': must be true or false"},
    {"unknown key", R"({"lights": [{"id": "spot", "brightness": 1}]})", "lights[0].brightness",
     "light 'spot': unknown key"},
    {"typo", R"({"lights": [{"id": "spot", "intensty": 1}]})", "lights[0].intensty",
     "did you mean 'intensity'"},
    {"unknown top-level key", R"({"lights": [], "time": 3})", "time", "unknown key"},
    {"lights missing", R"({})", "lights", "required"},
    {"lights not a list", R"({"lights": {"id": "spot"}})", "lights", "array"},
    {"entry not an object", R"({"lights": ["spot"]})", "lights[0]", "object"},
    {"not an object", R"([1, 2])", "", "object"},
};

INSTANTIATE_TEST_SUITE_P(LightState, RejectedState, testing::ValuesIn(kBadStates),
                         [](const testing::TestParamInfo<BadState>& p) {
                           std::string name;
                           for (const char* c = p.param.what; *c != '\0'; ++c) {
                             name += std::isalnum(static_cast<unsigned char>(*c)) ? *c : '_';
                           }
                           return name;
                         });

TEST(LightState, NonFiniteNumbersBuiltInMemoryAreRejected) {
  // JSON text cannot carry NaN or infinity, but JSON built in code (the HTTP layer) can.
  const Scene scene = studio();
  for (const double bad :
       {std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::infinity()}) {
    json j = {{"lights", {{{"id", "spot"}, {"position", {0.0, bad, 0.0}}}}}};
    try {
      parse_light_state(j, scene);
      FAIL() << "accepted " << bad;
    } catch (const SceneError& e) {
      EXPECT_EQ(e.field(), "lights[0].position[1]");
      EXPECT_NE(e.message().find("finite"), std::string::npos) << e.what();
    }
  }
}

TEST(LightState, BoundsAreInclusive) {
  const Scene scene = studio();
  const LightState state = parse_light_state(json::parse(R"({"lights": [
      {"id": "spot", "intensity": 1e6, "color": [1000, 0, 1000]}]})"),
                                             scene);
  EXPECT_EQ(*state.lights[0].intensity, 1e6f);
  EXPECT_EQ(*state.lights[0].color, Rgb(1000.0f, 0.0f, 1000.0f));
}

TEST(LightState, DirectionsOfAnyFiniteLengthNormalise) {
  // In float, the length of the first overflows (it normalised to a zero vector, and the
  // service answered 500) and that of the second underflows.
  const Scene scene = studio();
  const LightState state = parse_light_state(json::parse(R"({"lights": [
      {"id": "spot", "direction": [3e38, -3e38, 0]},
      {"id": "panel1", "direction": [0, -1e-30, 0]}]})"),
                                             scene);
  expect_vec(*state.lights[0].direction, Vec3(1.0f, -1.0f, 0.0f) / std::sqrt(2.0f), 1e-6f);
  EXPECT_EQ(*state.lights[1].direction, Vec3(0.0f, -1.0f, 0.0f));
  Scene applied = scene;
  EXPECT_NO_THROW(apply_light_state(applied, state));
}

TEST(LightState, EmissionTimesIntensityAndColourMustStayFinite) {
  // Each number within its bound, yet the product with a scene's (huge) emission overflows.
  Scene scene = studio();
  scene.find_light("spot")->emission = Rgb(1e36f);
  const auto refused = [&](const std::string& text, const std::string& field) {
    try {
      parse_light_state(json::parse(text), scene);
      ADD_FAILURE() << "accepted: " << text;
    } catch (const SceneError& e) {
      EXPECT_EQ(e.field(), field) << e.what();
      EXPECT_NE(e.message().find("light 'spot': intensity x color x the scene's emission"),
                std::string::npos)
          << e.what();
    }
  };
  refused(R"({"lights": [{"id": "spot", "intensity": 1e6}]})", "lights[0].intensity");
  refused(R"({"lights": [{"id": "spot", "color": [1, 1000, 1]}]})", "lights[0].color");
  // The light's current intensity counts when the change sends only a colour.
  scene.find_light("spot")->intensity = 100.0f;
  refused(R"({"lights": [{"id": "spot", "color": 10}]})", "lights[0].color");
  // Small enough: accepted; and a change of other fields is not held to it.
  EXPECT_NO_THROW(
      parse_light_state(json::parse(R"({"lights": [{"id": "spot", "color": 1}]})"), scene));
  scene.find_light("spot")->intensity = 1e6f;
  EXPECT_NO_THROW(
      parse_light_state(json::parse(R"({"lights": [{"id": "spot", "on": false}]})"), scene));
}

TEST(LightState, ApplyChangesOnlyWhatItMentions) {
  const Scene before = studio();
  Scene scene = before;
  apply_light_state(scene, parse_light_state(json::parse(R"({"lights": [
      {"id": "panel1", "intensity": 0.25},
      {"id": "spot", "color": [0.5, 0.5, 1], "on": false}
    ]})"),
                                             scene));
  ASSERT_EQ(scene.lights.size(), before.lights.size());
  expect_same_light(*scene.find_light("panel2"), *before.find_light("panel2"));

  Light panel1 = *before.find_light("panel1");
  panel1.intensity = 0.25f;
  expect_same_light(*scene.find_light("panel1"), panel1);

  Light spot = *before.find_light("spot");
  spot.color = Rgb(0.5f, 0.5f, 1.0f);
  spot.on = false;
  expect_same_light(*scene.find_light("spot"), spot);
  EXPECT_EQ(scene.find_light("spot")->scaled_emission(), Rgb(0.0f));

  // Geometry and everything else in the scene is untouched.
  EXPECT_EQ(scene.surfaces.size(), before.surfaces.size());
  EXPECT_EQ(scene.source_hash, before.source_hash);
}

TEST(LightState, ApplyMovesAndTurnsLights) {
  Scene scene = studio();
  apply_light_state(scene, parse_light_state(json::parse(R"({"lights": [
      {"id": "spot", "position": [1, 2, 1], "direction": [1, 0, 0]},
      {"id": "panel1", "direction": [1, 0, 0]}
    ]})"),
                                             scene));
  const Light& spot = *scene.find_light("spot");
  expect_vec(spot.position, Vec3(1, 2, 1), 1e-6f);
  expect_vec(spot.direction, Vec3(1, 0, 0), 1e-6f);
  // The panel faced down with its width along +X; turned to face +X, the width edge follows
  // the shortest rotation (90° about +Z: it now points up) and stays perpendicular.
  const Light& panel = *scene.find_light("panel1");
  expect_vec(panel.direction, Vec3(1, 0, 0), 1e-6f);
  expect_vec(panel.tangent, Vec3(0, 1, 0), 1e-6f);
  // Turning it all the way round (antiparallel) keeps a valid frame too.
  LightState flip;
  flip.lights.push_back(
      {"panel1", std::nullopt, Vec3(-1, 0, 0), std::nullopt, std::nullopt, std::nullopt});
  apply_light_state(scene, flip);
  EXPECT_NEAR(glm::dot(panel.tangent, panel.direction), 0.0f, 1e-6f);
  EXPECT_NEAR(glm::length(panel.tangent), 1.0f, 1e-6f);
}

TEST(LightState, ApplyRejectsUnknownIdsWithoutChangingAnything) {
  const Scene before = studio();
  Scene scene = before;
  LightState state;
  state.lights.push_back(
      {"spot", std::nullopt, std::nullopt, std::nullopt, 0.0f, std::nullopt, std::nullopt});
  state.lights.push_back(
      {"lamp", std::nullopt, std::nullopt, std::nullopt, 0.0f, std::nullopt, std::nullopt});
  try {
    apply_light_state(scene, state);
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "lights[1].id");
  }
  for (const Light& l : before.lights)
    expect_same_light(*scene.find_light(l.id), l);
}

TEST(LightState, ToJsonWritesOnlyPresentFieldsInShortForm) {
  LightState state;
  state.lights.push_back(
      {"spot", Vec3(0.1f, 2, 3), std::nullopt, std::nullopt, 0.3f, std::nullopt, true});
  const json j = to_json(state);
  const json expected = json::parse(
      R"({"lights": [{"id": "spot", "position": [0.1, 2, 3], "intensity": 0.3, "on": true}]})");
  EXPECT_EQ(j, expected) << j.dump();
  EXPECT_EQ(to_json(LightState{}), json::parse(R"({"lights": []})"));
}

TEST(LightState, ToJsonParseRoundTripIsExact) {
  const Scene scene = studio();
  LightState state;
  state.lights.push_back({"spot", Vec3(0.1f, -1.7f, 2.33333f), glm::normalize(Vec3(1, 2, 3)),
                          std::nullopt, 0.123456f, Rgb(1.0f, 0.9f, 0.8f), false});
  state.lights.push_back(
      {"panel2", std::nullopt, std::nullopt, std::nullopt, std::nullopt, Rgb(3.0f), std::nullopt});
  // Through text, as a client would send it.
  const LightState back = parse_light_state(json::parse(to_json(state).dump()), scene);
  ASSERT_EQ(back.lights.size(), 2u);
  for (std::size_t i = 0; i < 2; ++i) {
    const LightChange& a = state.lights[i];
    const LightChange& b = back.lights[i];
    EXPECT_EQ(a.id, b.id);
    EXPECT_EQ(a.position, b.position);
    EXPECT_EQ(a.intensity, b.intensity);
    EXPECT_EQ(a.color, b.color);
    EXPECT_EQ(a.on, b.on);
    ASSERT_EQ(a.direction.has_value(), b.direction.has_value());
    if (a.direction) expect_vec(*b.direction, *a.direction, 1e-6f);  // renormalised on parse
  }
}

TEST(LightState, CurrentStateCapturesAndRestoresEveryLight) {
  const Scene original = studio();
  const LightState saved = current_light_state(original);
  ASSERT_EQ(saved.lights.size(), 3u);
  for (const LightChange& c : saved.lights) {
    const Light& l = *original.find_light(c.id);
    ASSERT_TRUE(c.position && c.direction && c.intensity && c.color && c.on);
    EXPECT_EQ(*c.position, l.position);
    EXPECT_EQ(*c.direction, l.direction);
    EXPECT_EQ(*c.intensity, 1.0f);  // scene default
    EXPECT_EQ(*c.color, Rgb(1.0f));
    EXPECT_TRUE(*c.on);
  }
  // Change everything, then restore from the saved state (through JSON).
  Scene scene = original;
  apply_light_state(scene, parse_light_state(json::parse(R"({"lights": [
      {"id": "spot", "position": [0, 1, 0], "intensity": 3, "color": 0.5, "on": false},
      {"id": "panel2", "direction": [0, 0, 1]}
    ]})"),
                                             scene));
  EXPECT_NE(scene.find_light("spot")->position, original.find_light("spot")->position);
  apply_light_state(scene, parse_light_state(to_json(saved), scene));
  for (const Light& l : original.lights) {
    const Light& r = *scene.find_light(l.id);
    expect_vec(r.position, l.position, 1e-6f);
    expect_vec(r.direction, l.direction, 1e-6f);
    expect_vec(r.tangent, l.tangent, 1e-5f);
    EXPECT_EQ(r.intensity, l.intensity);
    EXPECT_EQ(r.color, l.color);
    EXPECT_EQ(r.on, l.on);
  }
}

TEST(LightState, LoadPrefixesTheFile) {
  const Scene scene = studio();
  const auto path = std::filesystem::path(testing::TempDir()) / "bad-state.json";
  std::ofstream(path) << R"({"lights": [{"id": "spot", "direction": [0, 0, 0]}]})";
  try {
    load_light_state(path, scene);
    FAIL() << "accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "lights[0].direction");
    EXPECT_EQ(std::string(e.what()),
              path.string() + ": lights[0].direction: light 'spot': direction has zero length");
  }
  std::ofstream(path) << R"({"lights": [{"id": "spot", "on": false}]})";
  const LightState ok = load_light_state(path, scene);
  ASSERT_EQ(ok.lights.size(), 1u);
  EXPECT_FALSE(*ok.lights[0].on);

  std::ofstream(path) << R"({"lights": [{"id": "spot", "on": false, "on": true}]})";
  try {
    load_light_state(path, scene);
    FAIL() << "accepted duplicate key";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "lights[0].on");
  }
  EXPECT_THROW(load_light_state(path.string() + ".missing", scene), SceneError);
}

// Random changes: each light mentioned or not, each field set or not.
LightState random_change(const Scene& scene, Rng& rng) {
  const auto unit = [&] {
    for (;;) {
      const Vec3 v(2 * rng.uniform() - 1, 2 * rng.uniform() - 1, 2 * rng.uniform() - 1);
      if (glm::length(v) > 0.2f) return glm::normalize(v);
    }
  };
  LightState state;
  for (const Light& l : scene.lights) {
    if (rng.uniform() < 0.3f) continue;
    LightChange c{l.id};
    if (rng.uniform() < 0.4f) c.position = Vec3(rng.uniform(), 1 + rng.uniform(), rng.uniform());
    if (rng.uniform() < 0.6f) c.direction = unit();
    if (rng.uniform() < 0.4f) c.intensity = 2 * rng.uniform();
    if (rng.uniform() < 0.3f) c.color = Rgb(rng.uniform(), rng.uniform(), rng.uniform());
    if (rng.uniform() < 0.3f) c.on = rng.uniform() < 0.5f;
    state.lights.push_back(c);
  }
  return state;
}

void expect_near_light(const Light& a, const Light& b) {
  SCOPED_TRACE(a.id);
  EXPECT_LT(glm::length(a.position - b.position), 1e-5f);
  EXPECT_LT(glm::length(a.direction - b.direction), 1e-5f);
  if (a.type == LightType::Rect) {  // only a rect's width edge shows
    EXPECT_LT(glm::length(a.tangent - b.tangent), 1e-4f);
  }
  EXPECT_EQ(a.intensity, b.intensity);
  EXPECT_EQ(a.color, b.color);
  EXPECT_EQ(a.on, b.on);
}

TEST(LightState, ComposingCompletedChangesEqualsApplyingThemInOrder) {
  // The studio's rects and spot, and a point light, turned -Y -> +Z -> +X and at random: a
  // rect's width edge depends on the way it turned, so changes merged by overwriting the
  // direction would end elsewhere (along +Y instead of -Z here).
  Scene scene = studio();
  Light point = *scene.find_light("spot");
  point.id = "bulb";
  point.type = LightType::Point;
  scene.lights.push_back(point);
  {
    Scene in_order = scene;
    LightState merged, uncompleted;
    for (const Vec3 d : {Vec3(0, -1, 0), Vec3(0, 0, 1), Vec3(1, 0, 0)}) {
      LightState turn;
      turn.lights.push_back(LightChange{"panel1"});
      turn.lights.back().direction = d;
      merged = compose(merged, complete(turn, in_order));
      uncompleted = compose(uncompleted, turn);
      apply_light_state(in_order, turn);
    }
    Scene at_once = scene, naive = scene;
    apply_light_state(at_once, merged);
    expect_near_light(*in_order.find_light("panel1"), *at_once.find_light("panel1"));
    EXPECT_LT(glm::length(in_order.find_light("panel1")->tangent - Vec3(0, 0, -1)), 1e-4f);
    // Merged without the tangents, the last direction turns the edge from the first one.
    apply_light_state(naive, uncompleted);
    EXPECT_GT(glm::length(naive.find_light("panel1")->tangent - Vec3(0, 0, -1)), 0.5f);
  }
  Rng rng(2026, 22);
  for (int run = 0; run < 200; ++run) {
    SCOPED_TRACE(run);
    Scene in_order = scene;
    LightState merged;
    const int n = 1 + static_cast<int>(rng.uniform() * 6);
    for (int k = 0; k < n; ++k) {
      const LightState change = random_change(scene, rng);
      // As the service does: completed against the lights as they stand when accepted.
      merged = compose(merged, complete(change, in_order));
      apply_light_state(in_order, change);
    }
    Scene at_once = scene;
    apply_light_state(at_once, merged);
    for (const Light& l : in_order.lights)
      expect_near_light(l, *at_once.find_light(l.id));
    // And through JSON, as stored events are.
    Scene from_json = scene;
    apply_light_state(from_json, parse_light_state(to_json(merged), scene));
    for (const Light& l : in_order.lights)
      expect_near_light(l, *from_json.find_light(l.id));
  }
}

TEST(LightState, ATangentNeedsADirectionAndMustNotBeParallelToIt) {
  const Scene scene = studio();
  const auto field_of = [&](const char* text) {
    try {
      (void)parse_light_state(nlohmann::json::parse(text), scene);
    } catch (const SceneError& e) {
      return e.field();
    }
    return std::string("accepted");
  };
  EXPECT_EQ(field_of(R"({"lights": [{"id": "panel1", "tangent": [1, 0, 0]}]})"),
            "lights[0].tangent");
  EXPECT_EQ(field_of(R"({"lights": [{"id": "panel1", "direction": [0, -1, 0],
                                     "tangent": [0, 2, 0]}]})"),
            "lights[0].tangent");
  EXPECT_EQ(field_of(R"({"lights": [{"id": "panel1", "direction": [0, -1, 0],
                                     "tangent": [0, 0, 0]}]})"),
            "lights[0].tangent");
  EXPECT_EQ(field_of(R"({"lights": [{"id": "panel1", "direction": [0, -1, 0],
                                     "tangent": [1, 0.5, 0]}]})"),
            "accepted");
}

TEST(LightState, AStateBuiltInCodeIsValidatedAsItsJsonWouldBe) {
  // A tracker's change reaches the timeline typed: the same checks as JSON, and the same result
  // as validating its JSON read back (what a replay from storage does), bit for bit.
  const Scene scene = studio();
  LightChange spot{"spot"};
  spot.position = Vec3(0.3f, 2.1f, -0.7f);
  spot.direction = Vec3(0.31f, -0.93f, 0.17f);  // not unit: normalised once
  spot.intensity = 0.37f;
  spot.color = Rgb(1.0f, 0.9f, 0.1f);
  LightChange panel{"panel1"};
  panel.direction = Vec3(0.0f, -1.0f, 0.2f);
  panel.tangent = Vec3(1.0f, 0.3f, 0.0f);  // made perpendicular to the direction
  const LightState typed{{spot, panel}};
  const LightState validated = validate_light_state(typed, scene);
  EXPECT_EQ(to_json(validated), to_json(parse_light_state(to_json(typed), scene)));
  EXPECT_EQ(to_json(validate_light_state(read_light_state(to_json(typed)), scene)),
            to_json(validated));
  EXPECT_NEAR(glm::length(*validated.lights[0].direction), 1.0f, 1e-6f);
  EXPECT_NEAR(glm::dot(*validated.lights[1].tangent, *validated.lights[1].direction), 0.0f, 1e-6f);

  const auto field_of = [&](const LightChange& c) {
    try {
      validate_light_state(LightState{{c}}, scene);
    } catch (const SceneError& e) {
      return e.field();
    }
    return std::string("accepted");
  };
  LightChange bad{"spot"};
  bad.intensity = std::numeric_limits<float>::quiet_NaN();
  EXPECT_EQ(field_of(bad), "lights[0].intensity");
  bad = LightChange{"spot"};
  bad.color = Rgb(1.0f, 2000.0f, 1.0f);
  EXPECT_EQ(field_of(bad), "lights[0].color[1]");
  bad = LightChange{"spot"};
  bad.direction = Vec3(0.0f, std::numeric_limits<float>::infinity(), 0.0f);
  EXPECT_EQ(field_of(bad), "lights[0].direction");
  bad = LightChange{"spot"};
  bad.tangent = Vec3(1.0f, 0.0f, 0.0f);
  EXPECT_EQ(field_of(bad), "lights[0].tangent");
  try {
    validate_light_state(LightState{{LightChange{"lamp"}}}, scene);
    ADD_FAILURE() << "accepted an unknown light";
  } catch (const UnknownLightError& e) {
    EXPECT_EQ(e.field(), "lights[0].id");
  }
}

}  // namespace
}  // namespace tilf

namespace tilf {
namespace {

LightChange addition(const Light& light) {
  LightChange c{light.id};
  c.added = light;
  return c;
}

LightChange removal(const std::string& id) {
  LightChange c{id};
  c.removed = true;
  return c;
}

// A point light of the scene format, as POST /v1/lights takes it.
Light bulb(const std::string& id, float x) {
  return parse_light(json{{"id", id},
                          {"type", "point"},
                          {"position", {x, 2.0, 0.5}},
                          {"intensity", {3, 2, 1}},
                          {"radius", 0.03},
                          {"color", 0.5}});
}

std::vector<std::string> ids(const Scene& s) {
  std::vector<std::string> out;
  for (const Light& l : s.lights)
    out.push_back(l.id);
  return out;
}

TEST(LightState, AdditionsAndRemovalsAreValidatedAgainstTheLightsAsTheyStand) {
  const Scene scene = studio();
  const LightState add{{addition(bulb("bulb", 0.2f))}};
  EXPECT_NO_THROW(validate_light_state(add, scene));
  Scene with = scene;
  apply_light_state(with, add);
  ASSERT_NE(with.find_light("bulb"), nullptr);
  expect_same_light(*with.find_light("bulb"), bulb("bulb", 0.2f));
  // The id exists: the same error whether validated or applied, and nothing changes.
  for (const auto& check :
       std::initializer_list<std::function<void()>>{[&] { validate_light_state(add, with); },
                                                    [&] {
                                                      Scene copy = with;
                                                      apply_light_state(copy, add);
                                                    }}) {
    try {
      check();
      ADD_FAILURE() << "an existing id was added again";
    } catch (const LightExistsError& e) {
      EXPECT_EQ(e.field(), "lights[0].id");
    }
  }
  EXPECT_THROW(validate_light_state(LightState{{removal("nothing")}}, scene), UnknownLightError);
  LightChange remove_and_dim = removal("spot");
  remove_and_dim.intensity = 0.5f;
  EXPECT_THROW(validate_light_state(LightState{{remove_and_dim}}, scene), SceneError);
  Light loud = bulb("loud", 0.0f);
  loud.emission = Rgb(3e38f);
  loud.intensity = 10.0f;
  try {
    validate_light_state(LightState{{addition(loud)}}, scene);
    ADD_FAILURE() << "an infinite emission was added";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "lights[0].intensity");
  }
  // Removed, the light is unknown to later changes.
  Scene without = scene;
  apply_light_state(without, LightState{{removal("spot")}});
  EXPECT_EQ(without.find_light("spot"), nullptr);
  EXPECT_EQ(without.lights.size(), scene.lights.size() - 1);
  EXPECT_THROW(validate_light_state(LightState{{LightChange{"spot"}}}, without), UnknownLightError);
}

TEST(LightState, AnAddedLightRoundTripsThroughJsonExactly) {
  LightChange c = addition(bulb("bulb", 0.1f));
  c.added->direction = glm::normalize(Vec3(0.3f, -1.0f, 0.1f));  // not what JSON normalises to
  c.added->cone_angle = 0.7f;
  const LightState back = read_light_state(to_json(LightState{{c, removal("spot")}}));
  ASSERT_EQ(back.lights.size(), 2u);
  ASSERT_TRUE(back.lights[0].added);
  expect_same_light(*back.lights[0].added, *c.added);
  EXPECT_FALSE(back.lights[0].removed);
  EXPECT_TRUE(back.lights[1].removed);
  EXPECT_FALSE(back.lights[1].added);
  json bad = to_json(LightState{{c}});
  bad["lights"][0]["add"]["id"] = "other";
  EXPECT_THROW(read_light_state(bad), SceneError);
}

// Random changes with additions, removals and additions of removed ids: one composition
// applied at once leaves the lights, in the same order, as applying them one by one does.
TEST(LightState, ComposingAdditionsAndRemovalsEqualsApplyingThemInOrder) {
  const Scene scene = studio();
  Rng rng(2026, 23);
  for (int run = 0; run < 200; ++run) {
    SCOPED_TRACE(run);
    Scene in_order = scene;
    LightState merged;
    const int n = 1 + static_cast<int>(rng.uniform() * 8);
    for (int k = 0; k < n; ++k) {
      LightState change = random_change(in_order, rng);
      const std::string id = rng.uniform() < 0.3f ? "spot" : "bulb" + std::to_string(k % 3);
      if (in_order.find_light(id) != nullptr && rng.uniform() < 0.5f) {
        std::erase_if(change.lights, [&](const LightChange& c) { return c.id == id; });
        change.lights.push_back(removal(id));
      } else if (in_order.find_light(id) == nullptr) {
        change.lights.push_back(addition(bulb(id, rng.uniform())));
        if (rng.uniform() < 0.5f) change.lights.back().intensity = 2 * rng.uniform();
      }
      change = validate_light_state(change, in_order);
      merged = compose(merged, complete(change, in_order));
      apply_light_state(in_order, change);
    }
    Scene at_once = scene;
    apply_light_state(at_once, merged);
    ASSERT_EQ(ids(at_once), ids(in_order));
    for (const Light& l : in_order.lights)
      expect_near_light(l, *at_once.find_light(l.id));
    Scene from_json = scene;
    apply_light_state(from_json, read_light_state(to_json(merged)));
    ASSERT_EQ(ids(from_json), ids(in_order));
  }
}

}  // namespace
}  // namespace tilf
