// Lights added and removed over HTTP: POST /v1/lights and DELETE /v1/lights/{id}, their
// answers and errors, the timeline and stream showing them, and frames and slices at times
// before, between and after them.
#include <gtest/gtest.h>

#include "api_fixture.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

nlohmann::json lamp() {
  return {{"id", "lamp"},      {"type", "point"}, {"position", {1.5, 2.5, 1.5}},
          {"intensity", 40.0}, {"radius", 0.04},  {"color", {1.0, 0.6, 0.3}}};
}

// One light's JSON with a field set (null: removed).
nlohmann::json lamp_with(const std::string& key, const nlohmann::json& value) {
  nlohmann::json l = lamp();
  if (value.is_null()) {
    l.erase(key);
  } else {
    l[key] = value;
  }
  return l;
}

TEST(ApiLights, AddedAndRemovedThroughTheApiAndTheTimeline) {
  Service s("lights");
  auto c = s.client();
  const std::string slice = "/v1/ilf/slice?at=0,1,0&res=16x8&format=exr";
  const std::string frame = "/v1/frames?width=16&height=12&spp=1&format=exr";
  const auto slice0 = c.Get(slice.c_str());
  const auto frame0 = c.Get(frame.c_str());
  ASSERT_EQ(slice0->status, 200) << slice0->body;
  ASSERT_EQ(frame0->status, 200) << frame0->body;

  nlohmann::json add = lamp();
  add["t"] = 1.7e9;
  const auto added = post_json(c, "/v1/lights", add.dump());
  ASSERT_EQ(added->status, 201) << added->body;
  EXPECT_EQ(added->get_header_value("Location"), "/v1/lights/lamp");
  EXPECT_EQ(body_of(added),
            (nlohmann::json{{"event_id", 1}, {"version", 1}, {"t", 1.7e9}, {"id", "lamp"}}));
  // Refused, naming the field; nothing stored.
  expect_error(post_json(c, "/v1/lights", lamp().dump()), 409, "conflict", "id");
  nlohmann::json other = lamp_with("position", {0.0, 50.0, 0.0});
  other["id"] = "other";
  expect_error(post_json(c, "/v1/lights", other.dump()), 400, "invalid", "position");
  other["position"] = {-1.5, 1.0, -2.48};  // inside screen1's box
  expect_error(post_json(c, "/v1/lights", other.dump()), 400, "invalid", "position");
  other["position"] = {0.0, 1e39, 0.0};  // beyond float
  expect_error(post_json(c, "/v1/lights", other.dump()), 400, "invalid", "position[1]");
  other["position"] = {0.0, 2.5, 0.0};
  other["radius"] = 1e30;
  expect_error(post_json(c, "/v1/lights", other.dump()), 400, "invalid", "radius");
  other["radius"] = 0.04;
  other["intensity"] = 3e38;
  other["color"] = 100;
  expect_error(post_json(c, "/v1/lights", other.dump()), 400, "invalid", "intensity");
  other.erase("color");
  other["raduis"] = 1;
  expect_error(post_json(c, "/v1/lights", other.dump()), 400, "invalid", "raduis");
  expect_error(post_json(c, "/v1/lights", lamp_with("type", "laser").dump()), 400, "invalid",
               "type");
  expect_error(
      post_json(c, "/v1/lights", R"({"id": "x", "type": "point", "position": [0, 2, NaN]})"), 400,
      "malformed_json");
  expect_error(post_json(c, "/v1/lights", "[1]"), 400, "invalid", "");
  EXPECT_EQ(s.timeline->size(), 1u);

  const nlohmann::json listed = body_of(c.Get("/v1/lights"));
  ASSERT_EQ(listed.at("lights").size(), 4u);
  EXPECT_EQ(listed.at("lights")[3].at("id"), "lamp");
  const nlohmann::json one = body_of(c.Get("/v1/lights/lamp"));
  EXPECT_TRUE(one.at("captured").is_null());
  EXPECT_EQ(one.at("model").at("type"), "point");
  EXPECT_FLOAT_EQ(one.at("light").at("position")[0].get<float>(), 1.5f);

  ASSERT_EQ(post_json(c, "/v1/changes",
                      R"({"t": 1700000001, "lights": [{"id": "lamp", "intensity": 0.5}]})")
                ->status,
            202);
  const auto removed = c.Delete("/v1/lights/spot?t=1700000002");
  ASSERT_EQ(removed->status, 202) << removed->body;
  EXPECT_EQ(body_of(removed).at("event_id"), 3);
  expect_error(c.Delete("/v1/lights/spot"), 404, "unknown_light", "id");
  expect_error(c.Get("/v1/lights/spot"), 404, "unknown_light", "id");
  expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.5)), 400, "unknown_light",
               "lights[0].id");
  expect_error(post_json(c, "/v1/changes", R"({"lights": [{"id": "lamp", "remove": true}]})"), 400,
               "invalid", "lights[0].remove");
  EXPECT_EQ(s.timeline->size(), 3u);
  ASSERT_TRUE(s.temporal->wait_applied(3, 30s));

  // Slices and frames at t: the capture before the addition, the lamp after, the spot gone.
  const auto at = [&](const std::string& path, const std::string& t) {
    const auto r = c.Get((path + "&t=" + t).c_str());
    EXPECT_EQ(r->status, 200) << r->body;
    return r->body;
  };
  EXPECT_EQ(at(slice, "1699999999"), slice0->body);
  EXPECT_EQ(at(frame, "1699999999"), frame0->body);
  const std::string lit = at(slice, "1700000000.5"), dimmed = at(slice, "1700000001.5");
  const std::string gone = at(slice, "1700000002.5");
  EXPECT_NE(lit, slice0->body);
  EXPECT_NE(dimmed, lit);
  EXPECT_NE(gone, dimmed);
  EXPECT_NE(at(frame, "1700000000.5"), frame0->body);

  // The timeline and the stream show both kinds of event.
  const nlohmann::json events = body_of(c.Get("/v1/timeline?after=0")).at("events");
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].at("state"), (nlohmann::json{{"add", lamp()}}));
  EXPECT_EQ(events[2].at("state"), (nlohmann::json{{"remove", "spot"}}));
  SseReader stream(s.api->port(), {}, "/v1/timeline/stream?after=0",
                   [](const auto& ev) { return change_ids(ev).size() >= 3; });
  ASSERT_TRUE(stream.wait(30s));
  std::vector<nlohmann::json> states;
  for (const SseEvent& e : stream.events()) {
    if (e.event == "change") states.push_back(nlohmann::json::parse(e.data).at("state"));
  }
  ASSERT_EQ(states.size(), 3u);
  EXPECT_EQ(states[0], events[0].at("state"));
  EXPECT_EQ(states[2], events[2].at("state"));
}

TEST(ApiLights, AdditionsAndRemovalsNeedTheTokenAndRetriesKeepOneEvent) {
  ApiOptions options;
  options.token = "s3cret-token";
  Service s("lights-token", options);
  auto c = s.client();
  expect_error(post_json(c, "/v1/lights", lamp().dump()), 401, "unauthorized", "Authorization");
  expect_error(c.Delete("/v1/lights/spot"), 401, "unauthorized", "Authorization");
  EXPECT_EQ(s.timeline->size(), 0u);
  const httplib::Headers auth = {{"Authorization", "Bearer s3cret-token"},
                                 {"Idempotency-Key", "lamp-1"}};
  const auto first = post_json(c, "/v1/lights", lamp().dump(), auth);
  const auto again = post_json(c, "/v1/lights", lamp().dump(), auth);
  ASSERT_EQ(first->status, 201) << first->body;
  ASSERT_EQ(again->status, 201) << again->body;
  EXPECT_EQ(again->body, first->body);
  EXPECT_EQ(again->get_header_value("Idempotent-Replayed"), "true");
  EXPECT_EQ(again->get_header_value("Location"), "/v1/lights/lamp");
  // The same key on another route is another request.
  expect_error(post_json(c, "/v1/changes", lamp().dump(), auth), 422, "idempotency_key_reused",
               "Idempotency-Key");
  EXPECT_EQ(s.timeline->size(), 1u);
  httplib::Headers bearer = {{"Authorization", "Bearer s3cret-token"}};
  const auto removed = c.Delete("/v1/lights/lamp", bearer);
  ASSERT_EQ(removed->status, 202) << removed->body;
  EXPECT_EQ(s.timeline->size(), 2u);
}

}  // namespace
}  // namespace tilf::server::test
