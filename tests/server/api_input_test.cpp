// Client input the service must refuse with a 400 naming the field, without crashing and
// without changing anything (issue 18, points 2, 7 and 12): JSON nested a million deep,
// duplicate keys, numbers that overflow to infinity once multiplied, slice directions and a
// session's exposure out of range.
#include <sqlite3.h>

#include <cmath>
#include <string>

#include "api_fixture.hpp"

namespace tilf::server::test {
namespace {

std::string nested_arrays(std::size_t depth) {
  return std::string(depth, '[') + std::string(depth, ']');
}

std::string repeat(const std::string& s, std::size_t n) {
  std::string out;
  for (std::size_t i = 0; i < n; ++i)
    out += s;
  return out;
}

// A body large enough for a million levels (2 MB) passes the size limit, as a chunked one
// did before the limit counted chunks.
ApiOptions big_bodies() {
  ApiOptions options;
  options.http.max_body_bytes = 4 << 20;
  return options;
}

void expect_message(const httplib::Result& r, const std::string& part) {
  ASSERT_TRUE(r);
  const nlohmann::json body = body_of(r);
  EXPECT_NE(body["error"]["message"].get<std::string>().find(part), std::string::npos) << r->body;
}

void expect_still_answering(httplib::Client& c) {
  const auto health = c.Get("/v1/health");
  ASSERT_TRUE(health) << httplib::to_string(health.error());
  EXPECT_EQ(health->status, 200) << health->body;
}

TEST(ApiInput, DeepJsonInAChangeIsRefusedAndTheServiceAnswers) {
  Service s("input-deep-change", big_bodies());
  auto c = s.client();
  const nlohmann::json lights_before = body_of(c.Get("/v1/lights"));
  // The body that crashed the process (SIGSEGV in nlohmann's recursive copy of it).
  const std::string body =
      R"({"lights": [{"id": "panel1", "x": )" + nested_arrays(1'000'000) + "}]}";
  const auto r = post_json(c, "/v1/changes", body);
  expect_error(r, 400, "invalid", "lights[0].x" + repeat("[0]", 61));
  expect_message(r, "nesting deeper than 64");
  expect_still_answering(c);
  EXPECT_EQ(body_of(c.Get("/v1/lights")), lights_before);
  EXPECT_EQ(s.timeline->last_id(), 0);
  // 64 levels are JSON the service reads (and refuses here only for the unknown key).
  expect_error(post_json(c, "/v1/changes",
                         R"({"lights": [{"id": "panel1", "x": )" + nested_arrays(61) + "}]}"),
               400, "invalid", "lights[0].x");
}

TEST(ApiInput, DeepJsonInASessionConfigIsRefusedAndTheServiceAnswers) {
  Service s("input-deep-session", big_bodies());
  auto c = s.client();
  const std::string body = R"({"source": "replay:///nope.mkv", "config": {"markers": )" +
                           nested_arrays(1'000'000) + "}}";
  const auto r = post_json(c, "/v1/sessions", body);
  expect_error(r, 400, "invalid", "config.markers" + repeat("[0]", 62));
  expect_message(r, "nesting deeper than 64");
  expect_still_answering(c);
  EXPECT_EQ(body_of(c.Get("/v1/sessions"))["sessions"], nlohmann::json::array());
}

TEST(ApiInput, DuplicateKeysAreRefused) {
  Service s("input-duplicates");
  auto c = s.client();
  const nlohmann::json lights_before = body_of(c.Get("/v1/lights"));
  const auto change = post_json(
      c, "/v1/changes", R"({"lights": [{"id": "spot", "intensity": 0.5, "intensity": 2}]})");
  expect_error(change, 400, "invalid", "lights[0].intensity");
  expect_message(change, "duplicate key");
  expect_error(
      post_json(c, "/v1/changes", R"({"lights": [{"id": "spot", "on": false}], "lights": []})"),
      400, "invalid", "lights");
  expect_error(
      post_json(c, "/v1/sessions",
                R"({"source": "replay:///a.mkv", "source": "v4l2:///dev/video0", "config": {}})"),
      400, "invalid", "source");
  EXPECT_EQ(body_of(c.Get("/v1/lights")), lights_before);
  EXPECT_EQ(s.timeline->last_id(), 0);
}

TEST(ApiInput, IntensitiesAndColoursThatOverflowAreRefused) {
  Service s("input-overflow");
  auto c = s.client();
  const nlohmann::json lights_before = body_of(c.Get("/v1/lights"));
  const auto refused = [&](const std::string& light, const std::string& field,
                           const std::string& body) {
    SCOPED_TRACE(body);
    expect_error(
        post_json(c, "/v1/changes", R"({"lights": [{"id": ")" + light + "\", " + body + "}]}"), 400,
        "invalid", "lights[0]." + field);
  };
  // Each fits a float: they were stored, and slices and frames held infinity from then on.
  refused("panel1", "intensity", R"("intensity": 3.4e38)");
  refused("spot", "intensity", R"("intensity": 1e7)");
  refused("spot", "color", R"("color": 3.4e38)");
  refused("panel2", "color[2]", R"("color": [1, 1, 3.4e38])");
  refused("panel2", "color[0]", R"("color": [1e4, 1, 1])");
  expect_still_answering(c);
  EXPECT_EQ(body_of(c.Get("/v1/lights")), lights_before);
  EXPECT_EQ(s.timeline->last_id(), 0);
}

TEST(ApiInput, ADirectionWhoseFloatLengthOverflowsIsNormalised) {
  // Its float length is infinite: it normalised to a zero vector, and the service answered 500.
  Service s("input-direction");
  auto c = s.client();
  const auto r = post_json(c, "/v1/changes",
                           R"({"lights": [{"id": "spot", "direction": [0, -3e38, -3e38]}]})");
  ASSERT_TRUE(r);
  ASSERT_EQ(r->status, 202) << r->body;
  const nlohmann::json lights = body_of(c.Get("/v1/lights"));
  for (const auto& l : lights["lights"]) {
    if (l["id"] != "spot") continue;
    const auto d = l["direction"];
    EXPECT_NEAR(d[0].get<double>(), 0.0, 1e-6);
    EXPECT_NEAR(d[1].get<double>(), -std::sqrt(0.5), 1e-6);
    EXPECT_NEAR(d[2].get<double>(), -std::sqrt(0.5), 1e-6);
  }
}

TEST(ApiInput, SliceNumbersOutOfRangeAreRefused) {
  Service s("input-slice");
  auto c = s.client();
  for (const char* query :
       {"face=%2By&dir=0,1e300", "face=%2By&dir=45,-1e300", "face=%2By&dir=0,361"}) {
    SCOPED_TRACE(query);
    expect_error(c.Get((std::string("/v1/ilf/slice?") + query).c_str()), 400, "invalid", "dir");
  }
  expect_error(c.Get("/v1/ilf/slice?at=1e300,1,0"), 400, "invalid", "at");
  expect_error(c.Get("/v1/ilf/slice?at=0,1e39,0"), 400, "invalid", "at");
  // The bounds themselves are fine.
  const auto ok = c.Get("/v1/ilf/slice?face=%2By&dir=90,-360&format=exr");
  ASSERT_TRUE(ok);
  EXPECT_EQ(ok->status, 200) << ok->body;
}

TEST(ApiInput, ASessionsExposureIsBounded) {
  Service s("input-exposure");
  auto c = s.client();
  for (const char* exposure : {"1e300", "1e7", "1e-300", "0"}) {
    SCOPED_TRACE(exposure);
    expect_error(
        post_json(c, "/v1/sessions",
                  std::string(R"({"source": "replay:///nope.mkv", "config": {}, "exposure": )") +
                      exposure + "}"),
        400, "invalid", "exposure");
  }
  EXPECT_EQ(body_of(c.Get("/v1/sessions"))["sessions"], nlohmann::json::array());
}

TEST(StoredInput, AStoredStateNestedTooDeepIsATimelineError) {
  const std::filesystem::path db = temp_dir("input-stored") / "timeline.sqlite";
  SqliteTimeline(db).append(1, "test", nlohmann::json{{"lights", nlohmann::json::array()}});
  // Written behind tilf's back: a damaged or foreign file.
  sqlite3* raw = nullptr;
  ASSERT_EQ(sqlite3_open(db.c_str(), &raw), SQLITE_OK);
  const std::string sql = "UPDATE events SET state = '" + nested_arrays(100'000) + "'";
  EXPECT_EQ(sqlite3_exec(raw, sql.c_str(), nullptr, nullptr, nullptr), SQLITE_OK);
  sqlite3_close(raw);
  const SqliteTimeline timeline(db);
  try {
    timeline.after(0, 10);
    FAIL() << "read a state nested 100000 deep";
  } catch (const TimelineError& e) {
    EXPECT_NE(std::string(e.what()).find("event 1 holds an unreadable state"), std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("nesting deeper than 64"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace tilf::server::test
