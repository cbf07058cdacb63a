// The /v1 API over real HTTP on 127.0.0.1 with a real SQLite timeline (docs/api.md).
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/image_io.hpp>

#include <algorithm>
#include <barrier>
#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <set>

#include "api_fixture.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

TEST(Api, OpenApiDocumentsExactlyTheServedRoutes) {
  Service s("openapi");
  auto c = s.client();
  const auto r = c.Get("/v1/openapi.json");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 200);
  const nlohmann::json doc = nlohmann::json::parse(r->body);
  EXPECT_EQ(doc.at("openapi").get<std::string>().substr(0, 2), "3.");
  std::set<std::pair<std::string, std::string>> documented, served;
  for (const auto& [path, ops] : doc.at("paths").items()) {
    for (const auto& [method, op] : ops.items()) {
      std::string m = method;
      std::transform(m.begin(), m.end(), m.begin(), ::toupper);
      documented.insert({m, path});
      EXPECT_TRUE(op.contains("responses")) << method << " " << path;
    }
  }
  for (const RouteInfo& route : s.api->routes())
    served.insert({route.method, route.path});
  EXPECT_EQ(documented, served);

  // And each of them is really answered by a handler (not the "no route" fallback).
  for (const auto& [method, path] : served) {
    // Endless: covered by the SSE and frame stream tests.
    if (path == "/v1/timeline/stream" || path == "/v1/frames/stream") continue;
    std::string concrete = path;  // "{id}" → "spot"
    if (const auto open = concrete.find('{'); open != std::string::npos)
      concrete.replace(open, concrete.find('}') - open + 1, "spot");
    httplib::Result res = method == "GET"    ? c.Get(concrete.c_str())
                          : method == "POST" ? c.Post(concrete.c_str(), "{}", "application/json")
                                             : c.Delete(concrete.c_str());
    ASSERT_TRUE(res) << method << " " << concrete;
    if (res->status == 404) {
      // A handler's 404 names the missing resource; the fallback's names no field.
      EXPECT_FALSE(body_of(res)["error"]["field"].is_null()) << method << " " << concrete;
    }
    EXPECT_NE(res->status, 405) << method << " " << concrete;
  }
}

TEST(Api, HealthSceneAndLights) {
  Service s("scene");
  auto c = s.client();
  const nlohmann::json health = body_of(c.Get("/v1/health"));
  EXPECT_EQ(health.at("status"), "ok");
  EXPECT_EQ(health.at("events"), 0);

  const nlohmann::json scene = body_of(c.Get("/v1/scene"));
  EXPECT_EQ(scene.at("ilf").at("representation"), "atlas");
  EXPECT_EQ(scene.at("ilf").at("texels"), studio().ilf->atlas->texel_count());
  EXPECT_EQ(scene.at("ilf").at("light_models").size(), studio().room.lights.size());
  EXPECT_EQ(scene.at("capture_region").at("min").size(), 3u);
  EXPECT_EQ(scene.at("dcp").at("upoints"), 512);
  const nlohmann::json& scales = scene.at("dcp").at("emission_scale");
  EXPECT_EQ(scales.size(), studio().room.lights.size());
  for (const Light& l : studio().room.lights) {
    EXPECT_GE(scales.at(l.id).get<double>(), 0.25) << l.id;
    EXPECT_LE(scales.at(l.id).get<double>(), 4.0) << l.id;
  }

  const nlohmann::json lights = body_of(c.Get("/v1/lights"));
  ASSERT_EQ(lights.at("lights").size(), studio().room.lights.size());
  EXPECT_EQ(lights.at("event_id"), 0);
  const nlohmann::json spot = body_of(c.Get("/v1/lights/spot"));
  EXPECT_EQ(spot.at("light").at("id"), "spot");
  EXPECT_EQ(spot.at("light"), spot.at("captured"));
  expect_error(c.Get("/v1/lights/nowhere"), 404, "unknown_light", "id");

  const auto posted = post_json(c, "/v1/changes", intensity_change("spot", 0.25));
  ASSERT_TRUE(posted);
  ASSERT_EQ(posted->status, 202) << posted->body;
  const nlohmann::json after = body_of(c.Get("/v1/lights/spot"));
  EXPECT_FLOAT_EQ(after.at("light").at("intensity").get<float>(), 0.25f);
  EXPECT_NE(after.at("light"), after.at("captured"));
  EXPECT_EQ(after.at("event_id"), 1);
}

TEST(Api, ChangesAreAcceptedDurablyAndAppearOnTheTimeline) {
  Service s("changes");
  auto c = s.client();
  const double t0 = 1.7e9;  // explicit times
  std::vector<std::int64_t> ids;
  for (int i = 0; i < 5; ++i) {
    nlohmann::json body = nlohmann::json::parse(intensity_change("panel1", 0.1 * (i + 1)));
    body["t"] = t0 + i;
    const auto r = post_json(c, "/v1/changes", body.dump());
    ASSERT_TRUE(r);
    ASSERT_EQ(r->status, 202) << r->body;
    const nlohmann::json a = nlohmann::json::parse(r->body);
    EXPECT_EQ(a.at("version"), a.at("event_id"));
    EXPECT_DOUBLE_EQ(a.at("t").get<double>(), t0 + i);
    ids.push_back(a.at("event_id"));
  }
  EXPECT_EQ(ids, (std::vector<std::int64_t>{1, 2, 3, 4, 5}));
  // One body with many lights is one event.
  const auto many = post_json(
      c, "/v1/changes",
      R"({"lights": [{"id": "panel1", "on": false}, {"id": "spot", "color": [1, 0.5, 0.2]}]})");
  ASSERT_EQ(many->status, 202) << many->body;
  EXPECT_EQ(body_of(many).at("event_id"), 6);
  EXPECT_EQ(s.timeline->size(), 6u);  // in SQLite already

  const nlohmann::json range = body_of(c.Get(
      ("/v1/timeline?from=" + std::to_string(t0 + 1) + "&to=" + std::to_string(t0 + 3)).c_str()));
  ASSERT_EQ(range.at("events").size(), 3u) << range.dump();
  EXPECT_EQ(range.at("events")[0].at("id"), 2);
  EXPECT_EQ(range.at("events")[0].at("source"), "http");
  EXPECT_EQ(range.at("events")[0].at("version"), 2);
  EXPECT_FALSE(range.at("truncated"));
  EXPECT_EQ(range.at("last_id"), 6);
  const nlohmann::json page = body_of(c.Get("/v1/timeline?after=4&limit=1"));
  ASSERT_EQ(page.at("events").size(), 1u);
  EXPECT_EQ(page.at("events")[0].at("id"), 5);
  EXPECT_TRUE(page.at("truncated"));

  ASSERT_TRUE(s.temporal->wait_applied(6, 30s));
  const nlohmann::json all = body_of(c.Get("/v1/timeline"));
  ASSERT_EQ(all.at("events").size(), 6u);
  EXPECT_EQ(all.at("applied_version"), 6);
  for (const auto& e : all.at("events"))
    EXPECT_TRUE(e.at("applied"));
}

TEST(Api, BadInputIsRefusedWithTheErrorShapeAndChangesNothing) {
  ApiOptions options;
  options.http.max_body_bytes = 4096;
  Service s("bad-input", options);
  auto c = s.client();
  for (double v : {0.5, 0.75})
    ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("spot", v))->status, 202);
  // Both applied first: the timeline's "applied" flags would otherwise change under the test.
  ASSERT_TRUE(s.temporal->wait_applied(2, 30s));
  const nlohmann::json before = body_of(c.Get("/v1/timeline"));
  const nlohmann::json lights_before = body_of(c.Get("/v1/lights"));

  const auto post = [&](const std::string& body) { return post_json(c, "/v1/changes", body); };
  expect_error(post(R"({"lights": [)"), 400, "malformed_json");
  expect_error(post(""), 400, "malformed_json");
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": NaN}]})"), 400, "malformed_json");
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": Infinity}]})"), 400,
               "malformed_json");
  expect_error(post("[1, 2]"), 400, "invalid", "");
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": "high"}]})"), 400, "invalid",
               "lights[0].intensity");
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": -1}]})"), 400, "invalid",
               "lights[0].intensity");
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": 1e999}]})"), 400, "invalid", "");
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": 1e308}]})"), 400, "invalid",
               "lights[0].intensity");
  expect_error(post(R"({"lights": [{"id": "spot", "brightness": 1}]})"), 400, "invalid");
  expect_error(post(R"({"lights": "spot"})"), 400, "invalid", "lights");
  expect_error(post(R"({"lights": []})"), 400, "invalid", "lights");
  expect_error(post(R"({})"), 400, "invalid");
  expect_error(post(R"({"lights": [{"id": "lamp9", "intensity": 1}]})"), 400, "unknown_light",
               "lights[0].id");
  expect_error(post(R"({"lights": [{"id": "spot", "position": [1e30, 0, 0]}]})"), 400, "invalid",
               "lights[0].position");
  expect_error(post(R"({"lights": [{"id": "spot", "direction": [0, 0, 0]}]})"), 400, "invalid",
               "lights[0].direction");
  expect_error(post(R"({"t": 1e300, "lights": [{"id": "spot", "on": true}]})"), 400, "invalid",
               "t");
  expect_error(post(R"({"t": "now", "lights": [{"id": "spot", "on": true}]})"), 400, "invalid",
               "t");
  expect_error(post(R"({"t": 1000, "lights": [{"id": "spot", "on": true}]})"), 409, "conflict",
               "t");
  // The second light is bad: the first must not be applied either.
  expect_error(post(R"({"lights": [{"id": "spot", "intensity": 0.1}, {"id": "x"}]})"), 400,
               "unknown_light", "lights[1].id");
  expect_error(
      post(R"({"lights": [{"id": "spot", "intensity": 0.)" + std::string(5000, '1') + "}]}"), 413,
      "payload_too_large");
  expect_error(c.Get("/v1/nothing"), 404, "not_found");
  expect_error(c.Get("/v2/health"), 404, "not_found");
  expect_error(c.Delete("/v1/changes"), 405, "method_not_allowed");
  expect_error(c.Get("/v1/timeline?from=abc"), 400, "invalid", "from");
  expect_error(c.Get("/v1/timeline?from=nan"), 400, "invalid", "from");
  expect_error(c.Get("/v1/timeline?to=inf"), 400, "invalid", "to");
  expect_error(c.Get("/v1/timeline?from=5&to=4"), 400, "invalid", "from");
  expect_error(c.Get("/v1/timeline?limit=0"), 400, "invalid", "limit");
  expect_error(c.Get("/v1/timeline?limit=99999999999999999999"), 400, "invalid", "limit");
  expect_error(c.Get("/v1/timeline?after=-1"), 400, "invalid", "after");
  expect_error(c.Get("/v1/ilf/slice"), 400, "invalid", "at");
  expect_error(c.Get("/v1/ilf/slice?at=0,1,0&face=%2By"), 400, "invalid", "face");
  expect_error(c.Get("/v1/ilf/slice?at=0,1"), 400, "invalid", "at");
  expect_error(c.Get("/v1/ilf/slice?at=50,1,0"), 400, "invalid", "at");
  expect_error(c.Get("/v1/ilf/slice?at=0,1,0&res=100000x100000"), 400, "too_large", "res");
  expect_error(c.Get("/v1/ilf/slice?at=0,1,0&res=0x4"), 400, "invalid", "res");
  expect_error(c.Get("/v1/ilf/slice?at=0,1,0&format=gif"), 400, "invalid", "format");
  expect_error(c.Get("/v1/ilf/slice?face=%2Bq"), 400, "invalid", "face");
  expect_error(c.Get("/v1/ilf/slice?face=%2By&dir=100,0"), 400, "invalid", "dir");
  expect_error(c.Get("/v1/ilf/slice?at=0,1,0&t=1e99"), 400, "invalid", "t");
  expect_error(c.Get("/v1/timeline/stream", {{"Last-Event-ID", "x"}}), 400, "invalid",
               "Last-Event-ID");
  expect_error(post_json(c, "/v1/sessions", R"({"source": 3, "config": {}})"), 400, "invalid",
               "source");
  expect_error(post_json(c, "/v1/sessions", R"({"source": "replay:///nope.mkv", "config": 1})"),
               400, "invalid", "config");
  expect_error(post_json(c, "/v1/sessions", R"({"source": "x", "config": {}, "extra": 1})"), 400,
               "invalid", "extra");
  expect_error(c.Get("/v1/sessions/none"), 404, "not_found", "id");
  expect_error(c.Delete("/v1/sessions/none"), 404, "not_found", "id");

  // Nothing accepted was lost or altered, nothing refused was added.
  EXPECT_EQ(body_of(c.Get("/v1/timeline")), before);
  EXPECT_EQ(body_of(c.Get("/v1/lights")), lights_before);
  EXPECT_EQ(s.timeline->size(), 2u);
  // The service still works.
  EXPECT_EQ(post_json(c, "/v1/changes", intensity_change("spot", 0.3))->status, 202);
}

TEST(Api, MutatingCallsNeedTheTokenWhenOneIsConfigured) {
  ApiOptions options;
  options.token = "s3cret-token";
  Service s("token", options);
  auto c = s.client();
  expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.5)), 401, "unauthorized",
               "Authorization");
  expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.5),
                         {{"Authorization", "Bearer s3cret-tokem"}}),
               401, "unauthorized");
  expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.5),
                         {{"Authorization", "Bearer s3cret-token2"}}),
               401, "unauthorized");
  expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.5),
                         {{"Authorization", "Basic s3cret-token"}}),
               401, "unauthorized");
  expect_error(c.Delete("/v1/sessions/abc"), 401, "unauthorized");
  expect_error(post_json(c, "/v1/sessions", "{}"), 401, "unauthorized");
  EXPECT_EQ(s.timeline->size(), 0u);
  // Reads stay open; the right token is taken.
  EXPECT_EQ(c.Get("/v1/lights")->status, 200);
  const auto ok = post_json(c, "/v1/changes", intensity_change("spot", 0.5),
                            {{"Authorization", "Bearer s3cret-token"}});
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 202) << ok->body;
  EXPECT_EQ(s.timeline->size(), 1u);
}

TEST(Api, StreamSendsChangesAndSnapshotNoticesAndResumesFromLastEventId) {
  Service s("stream");
  auto c = s.client();
  for (int i = 0; i < 3; ++i)
    ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("spot", 0.2 + 0.1 * i))->status, 202);
  ASSERT_TRUE(s.temporal->wait_applied(3, 30s));

  // From the start (after=0): the three stored events, then live ones.
  SseReader live(s.api->port(), {}, "/v1/timeline/stream?after=0",
                 [](const auto& ev) { return change_ids(ev).size() >= 5; });
  for (int i = 0; i < 2; ++i)
    ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("panel2", 0.5 + 0.1 * i))->status, 202);
  ASSERT_TRUE(live.wait(30s));
  EXPECT_EQ(change_ids(live.events()), (std::vector<std::int64_t>{1, 2, 3, 4, 5}));
  bool snapshot_seen = false;
  for (const SseEvent& e : live.events()) {
    const nlohmann::json data = nlohmann::json::parse(e.data);
    if (e.event == "snapshot") {
      EXPECT_TRUE(e.id.empty());  // notices do not move Last-Event-ID
      EXPECT_GE(data.at("version").get<int>(), 0);
      snapshot_seen = true;
    } else {
      EXPECT_EQ(e.event, "change");
      EXPECT_EQ(data.at("id").get<std::int64_t>(), std::stoll(e.id));
      EXPECT_TRUE(data.at("state").contains("lights"));
    }
  }
  EXPECT_TRUE(snapshot_seen);

  // Resume after 3: exactly 4 and 5, then a later one.
  SseReader resumed(s.api->port(), {{"Last-Event-ID", "3"}}, "/v1/timeline/stream",
                    [](const auto& ev) { return change_ids(ev).size() >= 3; });
  ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("panel1", 0.9))->status, 202);
  ASSERT_TRUE(resumed.wait(30s));
  EXPECT_EQ(change_ids(resumed.events()), (std::vector<std::int64_t>{4, 5, 6}));

  // Without Last-Event-ID: only what comes next; a snapshot notice of version 6 arrives.
  SseReader fresh(s.api->port(), {}, "/v1/timeline/stream", [](const auto& ev) {
    for (const SseEvent& e : ev) {
      if (e.event == "snapshot" && nlohmann::json::parse(e.data).at("version") == 7) return true;
    }
    return false;
  });
  std::this_thread::sleep_for(100ms);
  ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("panel1", 0.8))->status, 202);
  ASSERT_TRUE(fresh.wait(30s));
  EXPECT_EQ(change_ids(fresh.events()), (std::vector<std::int64_t>{7}));
}

TEST(Api, StopEndsOpenStreamsPromptly) {
  auto s = std::make_unique<Service>("stop");
  std::vector<std::unique_ptr<SseReader>> readers;
  for (int i = 0; i < 4; ++i)
    readers.push_back(std::make_unique<SseReader>(s->api->port(), httplib::Headers{},
                                                  "/v1/timeline/stream", nullptr));
  std::this_thread::sleep_for(300ms);  // the streams are open
  const auto t0 = std::chrono::steady_clock::now();
  s->api->stop();
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_LT(secs, 3.5);  // the keep-alive bound (2 s) plus a stream's wake-up
  for (auto& r : readers)
    EXPECT_TRUE(r->wait(5s));
  s->api->stop();  // idempotent
}

TEST(Api, StreamsBeyondTheLimitAreRefused) {
  ApiOptions options;
  options.max_streams = 2;
  Service s("stream-limit", options);
  SseReader a(s.api->port(), {}, "/v1/timeline/stream", nullptr);
  SseReader b(s.api->port(), {}, "/v1/timeline/stream", nullptr);
  std::this_thread::sleep_for(300ms);
  auto c = s.client();
  expect_error(c.Get("/v1/timeline/stream"), 503, "unavailable");
  EXPECT_EQ(c.Get("/v1/health")->status, 200);  // the request threads are still free
}

TEST(Api, ConcurrentPostersAndStreamReadersSeeOneCompleteTotalOrder) {
  Service s("concurrency");
  constexpr int kPosters = 4, kPosts = 40, kTotal = kPosters * kPosts;
  std::vector<std::unique_ptr<SseReader>> readers;
  for (int i = 0; i < 3; ++i) {
    readers.push_back(std::make_unique<SseReader>(
        s.api->port(), httplib::Headers{}, "/v1/timeline/stream?after=0",
        [](const auto& ev) { return change_ids(ev).size() >= static_cast<std::size_t>(kTotal); }));
  }
  std::mutex mutex;
  std::map<std::int64_t, std::string> acked;  // event id → body
  std::vector<std::thread> posters;
  const char* lights[] = {"spot", "panel1", "panel2", "spot"};
  for (int p = 0; p < kPosters; ++p) {
    posters.emplace_back([&, p] {
      auto c = s.client();
      for (int i = 0; i < kPosts; ++i) {
        const std::string body = intensity_change(lights[p], 0.01 * (p * kPosts + i + 1));
        const auto r = post_json(c, "/v1/changes", body);
        ASSERT_TRUE(r);
        ASSERT_EQ(r->status, 202) << r->body;
        const std::lock_guard lock(mutex);
        acked[nlohmann::json::parse(r->body).at("event_id")] = body;
      }
    });
  }
  // A reader of slices at the same time: readers never fail while writers write.
  std::thread slicer([&] {
    auto c = s.client();
    for (int i = 0; i < 5; ++i) {
      const auto r = c.Get("/v1/ilf/slice?face=%2By&format=exr");
      ASSERT_TRUE(r);
      EXPECT_EQ(r->status, 200);
    }
  });
  for (auto& t : posters)
    t.join();
  slicer.join();
  ASSERT_EQ(acked.size(), static_cast<std::size_t>(kTotal));

  const auto stored = s.timeline->after(0, 10000);
  ASSERT_EQ(stored.size(), static_cast<std::size_t>(kTotal));
  for (std::size_t i = 0; i < stored.size(); ++i) {
    EXPECT_EQ(stored[i].id, static_cast<std::int64_t>(i + 1));
    if (i > 0) {
      EXPECT_GE(stored[i].t_ns, stored[i - 1].t_ns);
    }
    const nlohmann::json sent = nlohmann::json::parse(acked.at(stored[i].id));
    EXPECT_EQ(stored[i].state, sent) << stored[i].id;
  }
  std::vector<std::int64_t> expected(kTotal);
  std::iota(expected.begin(), expected.end(), 1);
  for (auto& r : readers) {
    ASSERT_TRUE(r->wait(30s));
    EXPECT_EQ(change_ids(r->events()), expected);
  }
  ASSERT_TRUE(s.temporal->wait_applied(kTotal, 30s));
  const TemporalStats stats = s.temporal->stats();
  EXPECT_EQ(stats.applied_version, kTotal);
  EXPECT_LE(stats.dcp_runs + stats.coalesced, static_cast<std::uint64_t>(kTotal));
}

TEST(Api, SlicesAtTimesFollowTheTimeline) {
  Service s("slice");
  auto c = s.client();
  const auto before = c.Get("/v1/ilf/slice?at=0,1,0&res=32x16&format=exr");
  ASSERT_TRUE(before);
  ASSERT_EQ(before->status, 200) << before->body;
  EXPECT_EQ(before->get_header_value("Content-Type"), "image/x-exr");
  EXPECT_EQ(before->get_header_value("X-Tilf-Version"), "0");
  const auto png = c.Get("/v1/ilf/slice?at=0,1,0&res=32x16");
  ASSERT_EQ(png->status, 200);
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->body.substr(1, 3), "PNG");
  const Image decoded = decode_png(std::vector<unsigned char>(png->body.begin(), png->body.end()));
  EXPECT_EQ(decoded.width, 32);
  EXPECT_EQ(decoded.height, 16);

  nlohmann::json change = {
      {"t", 1.7e9},
      {"lights", {{{"id", "panel1"}, {"on", false}}, {{"id", "panel2"}, {"on", false}}}}};
  ASSERT_EQ(post_json(c, "/v1/changes", change.dump())->status, 202);
  ASSERT_TRUE(s.temporal->wait_applied(1, 30s));
  const auto dark = c.Get("/v1/ilf/slice?at=0,1,0&res=32x16&format=exr&t=1700000001");
  const auto past = c.Get("/v1/ilf/slice?at=0,1,0&res=32x16&format=exr&t=1699999999");
  ASSERT_EQ(dark->status, 200);
  ASSERT_EQ(past->status, 200);
  EXPECT_EQ(dark->get_header_value("X-Tilf-Version"), "1");
  EXPECT_EQ(past->get_header_value("X-Tilf-Version"), "0");
  EXPECT_EQ(past->body, before->body);  // the capture, bit for bit
  EXPECT_NE(dark->body, before->body);

  const auto face = c.Get("/v1/ilf/slice?face=%2By&dir=30,45&format=exr");
  ASSERT_EQ(face->status, 200) << face->body;
  const auto face_plus = c.Get("/v1/ilf/slice?face=+y&dir=30,45&format=exr");  // '+' as space
  ASSERT_EQ(face_plus->status, 200) << face_plus->body;
  EXPECT_EQ(face->body, face_plus->body);
}

TEST(Api, MetricsCountRequestsAndTheWorker) {
  Service s("metrics");
  auto c = s.client();
  for (int i = 0; i < 3; ++i)
    ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("spot", 0.4 + 0.1 * i))->status, 202);
  expect_error(post_json(c, "/v1/changes", "{"), 400, "malformed_json");
  expect_error(c.Get("/v1/none"), 404, "not_found");
  ASSERT_TRUE(s.temporal->wait_applied(3, 30s));
  const auto r = c.Get("/v1/metrics");
  ASSERT_EQ(r->status, 200);
  EXPECT_NE(r->get_header_value("Content-Type").find("text/plain"), std::string::npos);
  const std::string& m = r->body;
  for (const char* needle :
       {"tilf_http_requests_total{method=\"POST\",route=\"/v1/changes\",status=\"202\"} 3",
        "tilf_http_requests_total{method=\"POST\",route=\"/v1/changes\",status=\"400\"} 1",
        "tilf_http_requests_total{method=\"GET\",route=\"unmatched\",status=\"404\"} 1",
        "tilf_http_request_duration_seconds_bucket{method=\"POST\",route=\"/v1/"
        "changes\",le=\"+Inf\"} 4",
        "tilf_http_request_duration_seconds_count{method=\"POST\",route=\"/v1/changes\"} 4",
        "# TYPE tilf_http_request_duration_seconds histogram", "tilf_timeline_events 3",
        "tilf_timeline_commits_total 3",  // one after the other: no commit to share
        "tilf_snapshot_version 3", "tilf_dcp_runs_total ", "tilf_dcp_coalesced_changes_total ",
        "tilf_dcp_rays_total ", "tilf_sessions{state=\"running\"} 0", "tilf_sse_clients 0"}) {
    EXPECT_NE(m.find(needle), std::string::npos) << needle << "\n" << m;
  }
}

// ---- frames ------------------------------------------------------------------------------

// Which pixels of the studio's "closeup" camera see an object (pixel centres).
std::vector<bool> object_pixels(int width, int height) {
  const EmbreeDevice device;
  const ObjectSet objects = load_objects(kObjects);
  const ilf::IlfObjectRenderer lit(device, studio().room, objects, studio().ilf);
  const Camera& camera = objects.scene.cameras.at("closeup");
  std::vector<bool> mask;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      const Vec2 film((x + 0.5f) / width, (y + 0.5f) / height);
      const Ray ray = camera.generate(film, static_cast<float>(width) / height);
      mask.push_back(lit.renderer().view(ray) == ViewKind::Object);
    }
  }
  return mask;
}

TEST(Frames, AFrameAtTheCaptureIsAPngOrExrOfTheRequestedSize) {
  Service s("frames", with_objects());
  auto c = s.client();
  const auto png = c.Get("/v1/frames?camera=closeup&width=64&height=48&spp=2");
  ASSERT_TRUE(png);
  ASSERT_EQ(png->status, 200) << png->body;
  EXPECT_EQ(png->get_header_value("Content-Type"), "image/png");
  EXPECT_EQ(png->get_header_value("X-Tilf-Version"), "0");
  EXPECT_EQ(png->get_header_value("X-Tilf-Camera"), "closeup");
  EXPECT_TRUE(png->has_header("X-Tilf-Time"));
  const Image decoded = png_image(png);
  ASSERT_EQ(decoded.width, 64);
  ASSERT_EQ(decoded.height, 48);
  float brightest = 0.0f;
  for (const Rgb& p : decoded.pixels)
    brightest = std::max({brightest, p.r, p.g, p.b});
  EXPECT_GT(brightest, 0.1f);

  const auto exr = c.Get("/v1/frames?camera=closeup&width=64&height=48&spp=2&format=exr");
  ASSERT_EQ(exr->status, 200) << exr->body;
  EXPECT_EQ(exr->get_header_value("Content-Type"), "image/x-exr");
  const Image linear = exr_image(exr, s.dir);
  ASSERT_EQ(linear.width, 64);
  ASSERT_EQ(linear.height, 48);
  double sum = 0.0;
  for (const Rgb& p : linear.pixels) {
    ASSERT_TRUE(std::isfinite(p.r) && std::isfinite(p.g) && std::isfinite(p.b));
    sum += p.r + p.g + p.b;
  }
  EXPECT_GT(sum, 0.0);
  // Deterministic: the same request gives the same bytes.
  EXPECT_EQ(c.Get("/v1/frames?camera=closeup&width=64&height=48&spp=2")->body, png->body);

  // The default camera is the room's "main"; the scene lists what frames can use.
  const auto main = c.Get("/v1/frames?width=32&height=24&spp=1");
  ASSERT_EQ(main->status, 200) << main->body;
  EXPECT_EQ(main->get_header_value("X-Tilf-Camera"), "main");
  const nlohmann::json frames = body_of(c.Get("/v1/scene")).at("frames");
  EXPECT_EQ(frames.at("default_camera"), "main");
  EXPECT_EQ(frames.at("objects").size(), 3u);
  const auto& cams = frames.at("cameras");
  EXPECT_NE(std::find(cams.begin(), cams.end(), "closeup"), cams.end());
  EXPECT_NE(std::find(cams.begin(), cams.end(), "top"), cams.end());
  EXPECT_EQ(metric(c, "tilf_frames_rendered_total"), 4.0);
  EXPECT_EQ(metric(c, "tilf_snapshot_materializations_total"), 0.0);  // the capture: none
}

TEST(Frames, CompositeLayersAreOneMultichannelExrOfTheFrameItsAlphaAndMatte) {
  Service s("frames-layers", with_objects());
  auto c = s.client();
  constexpr int kW = 32, kH = 24;
  const std::string query = "/v1/frames?camera=closeup&width=32&height=24&spp=1&format=exr";
  const auto r = c.Get((query + "&layers=composite").c_str());
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(r->get_header_value("Content-Type"), "image/x-exr");
  EXPECT_EQ(r->get_header_value("X-Tilf-Camera"), "closeup");
  std::ofstream(s.dir / "layers.exr", std::ios::binary) << r->body;
  std::map<std::string, std::vector<float>> ch;
  for (ExrChannel& e : read_exr_channels(s.dir / "layers.exr"))
    ch[e.name] = std::move(e.values);
  for (const char* name : {"R", "G", "B", "A", "matte.R", "direct.G", "indirect.B", "difference.R",
                           "frame.R", "frame.G", "frame.B"})
    ASSERT_TRUE(ch.contains(name)) << name;
  // The same samples as the plain frame, bit for bit.
  const Image plain = exr_image(c.Get(query.c_str()), s.dir);
  for (std::size_t i = 0; i < plain.size(); ++i)
    ASSERT_EQ(ch["frame.G"][i], plain.pixels[i].g) << i;
  // One sample per pixel: alpha is 1 where the pixel's sample meets an object, else 0, and the
  // objects' colour is premultiplied by it.
  const std::vector<bool> centres = object_pixels(kW, kH);
  int covered = 0;
  for (std::size_t i = 0; i < centres.size(); ++i) {
    ASSERT_TRUE(ch["A"][i] == 0.0f || ch["A"][i] == 1.0f);
    EXPECT_EQ(ch["G"][i], ch["A"][i] == 1.0f ? plain.pixels[i].g : 0.0f);
    covered += ch["A"][i] == 1.0f && centres[i] ? 1 : 0;
  }
  EXPECT_GT(covered, 30);
}

TEST(Frames, WithoutObjectsTheRoomAloneIsRendered) {
  Service s("frames-room");
  auto c = s.client();
  const auto r = c.Get("/v1/frames?width=32&height=24&spp=1");
  ASSERT_EQ(r->status, 200) << r->body;
  EXPECT_EQ(png_image(r).width, 32);
  EXPECT_TRUE(body_of(c.Get("/v1/scene")).at("frames").at("objects").empty());
  expect_error(c.Get("/v1/frames?camera=closeup"), 400, "invalid", "camera");
}

TEST(Frames, BadInputIsRefusedNamingTheParameter) {
  Service s("frames-bad", with_objects());
  auto c = s.client();
  const std::string base = "/v1/frames?width=16&height=16&spp=1";
  const std::vector<std::pair<std::string, std::string>> cases = {
      {"width=0", "width"},
      {"width=-4", "width"},
      {"width=abc", "width"},
      {"width=1e3", "width"},
      {"width=16.5", "width"},
      {"width=99999999999999999999", "width"},
      {"height=", "height"},
      {"height=nan", "height"},
      {"spp=0", "spp"},
      {"spp=65", "spp"},
      {"spp=inf", "spp"},
      {"format=gif", "format"},
      {"camera=nowhere", "camera"},
      {"camera=", "camera"},
      {"t=nan", "t"},
      {"t=-inf", "t"},
      {"t=1e99", "t"},
      {"t=now", "t"},
      {"exposure=1e300", "exposure"},
      {"exposure=nan", "exposure"},
      {"layers=all", "layers"},
      {"layers=composite", "layers"},  // PNG holds no layers
      {"format=exr&layers=", "layers"},
  };
  for (const auto& [query, field] : cases) {
    SCOPED_TRACE(query);
    const auto r = c.Get(("/v1/frames?" + query).c_str());
    expect_error(r, 400, "invalid", field);
  }
  // Each dimension is fine, their product is not.
  expect_error(c.Get("/v1/frames?width=1920&height=1081"), 400, "too_large", "width");
  expect_error(c.Get("/v1/frames?width=2000000&height=1"), 400, "invalid", "width");
  EXPECT_EQ(metric(c, "tilf_frames_rendered_total"), 0.0);
  EXPECT_EQ(c.Get(base.c_str())->status, 200);  // the service still works
}

TEST(Frames, FramesFollowTheTimeline) {
  Service s("frames-timeline", with_objects());
  auto c = s.client();
  constexpr int kW = 64, kH = 48;
  const std::string query = "/v1/frames?camera=closeup&width=64&height=48&spp=4&format=exr";
  const auto start = c.Get(query.c_str());
  ASSERT_EQ(start->status, 200) << start->body;
  EXPECT_EQ(start->get_header_value("X-Tilf-Version"), "0");

  // The spot moves from the front of the room to its left side, aimed at the table.
  const nlohmann::json move = {
      {"t", 1.7e9},
      {"lights",
       {{{"id", "spot"}, {"position", {-2.2, 2.4, 0.3}}, {"direction", {2.2, -1.6, -0.3}}}}}};
  ASSERT_EQ(post_json(c, "/v1/changes", move.dump())->status, 202);
  ASSERT_TRUE(s.temporal->wait_applied(1, 30s));
  const auto moved = c.Get((query + "&t=1700000001").c_str());
  const auto before = c.Get((query + "&t=1699999999").c_str());
  const auto latest = c.Get(query.c_str());
  ASSERT_EQ(moved->status, 200) << moved->body;
  ASSERT_EQ(before->status, 200) << before->body;
  ASSERT_EQ(latest->status, 200) << latest->body;
  EXPECT_EQ(moved->get_header_value("X-Tilf-Version"), "1");
  EXPECT_EQ(moved->get_header_value("X-Tilf-Time").substr(0, 10), "1700000000");
  EXPECT_EQ(before->get_header_value("X-Tilf-Version"), "0");
  EXPECT_EQ(latest->get_header_value("X-Tilf-Version"), "1");
  EXPECT_EQ(before->body, start->body);  // the same version: the same frame, bit for bit
  EXPECT_EQ(latest->body, moved->body);

  // The objects are lit differently.
  const Image a = exr_image(start, s.dir), b = exr_image(moved, s.dir);
  const std::vector<bool> mask = object_pixels(kW, kH);
  double diff = 0.0, level = 0.0;
  int count = 0;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (!mask[i]) continue;
    const Rgb d = glm::abs(a.pixels[i] - b.pixels[i]);
    diff += d.r + d.g + d.b;
    level += a.pixels[i].r + a.pixels[i].g + a.pixels[i].b;
    ++count;
  }
  ASSERT_GT(count, kW * kH / 20) << "the objects fill too little of the closeup";
  EXPECT_GT(diff, 0.1 * level) << "mean object radiance change " << diff / count << " of "
                               << level / count;
}

TEST(Frames, ConcurrentFramesOfANewVersionMaterialiseItOnce) {
  ApiOptions options = with_objects();
  options.frames.max_renders = 2;
  options.frames.render_queue = 4;
  Service s("frames-once", options);
  auto c = s.client();
  ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("panel1", 0.2))->status, 202);
  ASSERT_TRUE(s.temporal->wait_applied(1, 30s));
  EXPECT_EQ(metric(c, "tilf_snapshot_materializations_total"), 0.0);

  constexpr int kClients = 4;
  std::barrier go(kClients);
  std::vector<std::string> bodies(kClients);
  std::vector<std::thread> clients;
  for (int k = 0; k < kClients; ++k) {
    clients.emplace_back([&, k] {
      auto own = s.client();
      go.arrive_and_wait();
      const auto r = own.Get("/v1/frames?camera=closeup&width=64&height=48&spp=1");
      ASSERT_TRUE(r);
      ASSERT_EQ(r->status, 200) << r->body;
      EXPECT_EQ(r->get_header_value("X-Tilf-Version"), "1");
      bodies[k] = r->body;
    });
  }
  for (auto& t : clients)
    t.join();
  for (int k = 1; k < kClients; ++k)
    EXPECT_EQ(bodies[k], bodies[0]);
  const std::string m = c.Get("/v1/metrics")->body;
  EXPECT_EQ(metric(m, "tilf_snapshot_materializations_total"), 1.0);
  EXPECT_EQ(metric(m, "tilf_snapshot_materialization_cache_hits_total"), kClients - 1.0);
  EXPECT_EQ(metric(m, "tilf_frames_rendered_total"), kClients);
  EXPECT_EQ(metric(m, "tilf_frame_render_seconds_count"), kClients);
  EXPECT_NE(m.find("tilf_frame_render_seconds_bucket{le=\"+Inf\"} 4"), std::string::npos) << m;
  EXPECT_EQ(metric(m, "tilf_frame_renders"), 0.0);

  // Slices read the same tables.
  ASSERT_EQ(c.Get("/v1/ilf/slice?at=0,1,0&res=16x8")->status, 200);
  EXPECT_EQ(metric(c, "tilf_snapshot_materializations_total"), 1.0);
  EXPECT_EQ(metric(c, "tilf_snapshot_materialization_cache_hits_total"), kClients);
}

TEST(Frames, OnlyTheNewestVersionsStayMaterialised) {
  ApiOptions options = with_objects();
  options.frames.cache = 2;
  Service s("frames-lru", options);
  auto c = s.client();
  for (int i = 0; i < 3; ++i) {
    nlohmann::json change = nlohmann::json::parse(intensity_change("panel2", 0.1 * (i + 1)));
    change["t"] = 1.7e9 + i;
    ASSERT_EQ(post_json(c, "/v1/changes", change.dump())->status, 202);
  }
  ASSERT_TRUE(s.temporal->wait_applied(3, 30s));
  const auto frame = [&](int i) {
    const auto r = c.Get(("/v1/frames?width=16&height=12&t=" + seconds_text(1.7e9 + i)).c_str());
    EXPECT_EQ(r->status, 200) << r->body;
    EXPECT_EQ(r->get_header_value("X-Tilf-Version"), std::to_string(i + 1));
    return r->body;
  };
  const std::string first = frame(0), second = frame(1);
  frame(0);  // version 1 is now the most recently used
  frame(2);  // evicts version 2
  EXPECT_EQ(metric(c, "tilf_snapshot_materializations_total"), 3.0);
  EXPECT_EQ(metric(c, "tilf_snapshot_tables_cached"), 2.0);
  // Each a table of the capture's size (what the cache's memory is, for a budget).
  EXPECT_EQ(metric(c, "tilf_snapshot_tables_cached_bytes"),
            2.0 * static_cast<double>(test::studio().ilf->memory_bytes()));
  EXPECT_GT(metric(c, "tilf_snapshot_cache_bytes"), 0.0);
  EXPECT_GT(metric(c, "tilf_frame_scenes_bytes"), 0.0);  // the object renderers' BVHs
  EXPECT_EQ(frame(0), first);                            // still cached
  EXPECT_EQ(metric(c, "tilf_snapshot_materializations_total"), 3.0);
  EXPECT_EQ(frame(1), second);  // rebuilt: the same table, the same frame
  EXPECT_EQ(metric(c, "tilf_snapshot_materializations_total"), 4.0);
}

TEST(Frames, LimitsAndTheRenderPoolAreEnforced) {
  ApiOptions options = with_objects();
  options.frames.max_pixels = 64 * 48;
  options.frames.max_spp = 4;
  options.frames.max_renders = 1;
  options.frames.render_queue = 1;
  Service s("frames-limits", options);
  auto c = s.client();
  expect_error(c.Get("/v1/frames?width=65&height=48"), 400, "too_large", "width");
  expect_error(c.Get("/v1/frames?width=16&height=16&spp=5"), 400, "invalid", "spp");
  expect_error(c.Get("/v1/frames"), 400, "too_large", "width");  // 640x360 by default
  EXPECT_EQ(c.Get("/v1/frames?width=64&height=48&spp=4")->status, 200);
  EXPECT_EQ(body_of(c.Get("/v1/scene")).at("frames").at("max_pixels"), 64 * 48);

  // The one slot taken: one request waits, the next is refused.
  RenderPool::Slot held = s.api->frames().pool().acquire();
  std::atomic<int> queued{0};  // the waiting request's status (-1: no answer)
  std::string queued_body;
  std::thread waiter([&] {
    auto own = s.client();
    const auto r = own.Get("/v1/frames?width=16&height=12&spp=1");
    if (r) queued_body = r->body;
    queued = r ? r->status : -1;
  });
  const auto deadline = std::chrono::steady_clock::now() + 10s;
  while (s.api->frames().pool().queued() < 1 && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(5ms);
  ASSERT_EQ(s.api->frames().pool().queued(), 1u);
  const auto refused = c.Get("/v1/frames?width=16&height=12&spp=1");
  expect_error(refused, 503, "unavailable");
  EXPECT_EQ(refused->get_header_value("Retry-After"), "1");
  EXPECT_EQ(metric(c, "tilf_frame_renders_queued"), 1.0);
  held.release();
  waiter.join();
  EXPECT_EQ(queued, 200) << queued_body;
  EXPECT_EQ(metric(c, "tilf_frame_renders_rejected_total"), 1.0);

  // A stop refuses the waiting frames instead of leaving them queued.
  held = s.api->frames().pool().acquire();
  std::thread stopped([&] {
    auto own = s.client();
    const auto r = own.Get("/v1/frames?width=16&height=12&spp=1");
    queued = r ? r->status : -1;
  });
  while (s.api->frames().pool().queued() < 1 && std::chrono::steady_clock::now() < deadline + 10s)
    std::this_thread::sleep_for(5ms);
  s.api->stop();
  stopped.join();
  EXPECT_TRUE(queued == 503 || queued == -1) << queued;  // -1: the connection closed first
  held.release();
}

TEST(Frames, ObjectsOutsideTheCaptureRegionAreRefusedAtStart) {
  const std::filesystem::path dir = temp_dir("frames-outside");
  std::ofstream(dir / "objects.json")
      << R"({"materials": {"m": {"type": "lambertian", "albedo": 0.5}},
             "objects": [{"name": "ball", "material": "m",
                          "sphere": {"center": [2, 1, 0], "radius": 0.1}}]})";
  ApiOptions options;
  options.frames.objects = dir / "objects.json";
  try {
    Service s("frames-outside-service", options);
    ADD_FAILURE() << "objects outside the region were accepted";
  } catch (const SceneError& e) {
    EXPECT_EQ(e.field(), "objects[0]");
    EXPECT_NE(std::string(e.what()).find("objects.json"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tilf::server::test
