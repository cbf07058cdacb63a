// The timeline behind POST /v1/changes over real HTTP: times that cannot poison it, a change
// that changes nothing, and a commit that fails (the database locked by another process) without
// disabling writes or showing what was not stored.
#include <chrono>
#include <cmath>

#include "api_fixture.hpp"
#include "sqlite_lock.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

double now_seconds() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

float spot_intensity(httplib::Client& c) {
  const nlohmann::json light = body_of(c.Get("/v1/lights/spot"));
  return light.at("light").at("intensity").get<float>();
}

TEST(ApiTimeline, TimesPastTheClockOrInt64NsAreRefused) {
  Service s("api-times");
  auto c = s.client();
  const auto post_at = [&](double t) {
    nlohmann::json body = nlohmann::json::parse(intensity_change("spot", 0.3));
    body["t"] = t;
    return post_json(c, "/v1/changes", body.dump());
  };
  expect_error(post_at(9e9), 400, "invalid", "t");  // year 2255: accepted before
  expect_error(post_at(now_seconds() + 60.0), 400, "invalid", "t");
  EXPECT_EQ(s.timeline->size(), 0u);
  const auto ok = post_at(now_seconds());
  ASSERT_EQ(ok->status, 202) << ok->body;
  // 5e10 s is past int64 ns: llround overflowed and answered version 0.
  expect_error(c.Get("/v1/frames?width=16&height=12&spp=1&t=5e10"), 400, "invalid", "t");
  expect_error(c.Get("/v1/ilf/slice?at=0,1,0&res=8x4&t=9.3e9"), 400, "invalid", "t");
  const auto far = c.Get("/v1/ilf/slice?at=0,1,0&res=8x4&format=exr&t=9.1e9");
  ASSERT_EQ(far->status, 200) << far->body;
  EXPECT_EQ(far->get_header_value("X-Tilf-Version"), "1");
}

TEST(ApiTimeline, AChangeThatChangesNothingAnswers200WithTheCurrentVersion) {
  Service s("api-unchanged");
  auto c = s.client();
  const auto first = post_json(c, "/v1/changes", intensity_change("spot", 0.25));
  ASSERT_EQ(first->status, 202) << first->body;
  const auto again = post_json(c, "/v1/changes", intensity_change("spot", 0.25));
  ASSERT_EQ(again->status, 200) << again->body;
  const nlohmann::json a = body_of(again);
  EXPECT_EQ(a.at("event_id"), 1);
  EXPECT_EQ(a.at("version"), 1);
  EXPECT_EQ(a.at("unchanged"), true);
  EXPECT_EQ(a.at("t"), body_of(first).at("t"));
  EXPECT_FALSE(again->has_header("Location"));
  EXPECT_EQ(s.timeline->size(), 1u);
  EXPECT_EQ(body_of(c.Get("/v1/timeline")).at("last_id"), 1);
}

// A service whose timeline gives up on a lock after 200 ms (5 s in tilf serve).
struct ImpatientService {
  std::filesystem::path dir = temp_dir("api-locked");
  std::unique_ptr<Timeline> timeline;
  std::unique_ptr<TemporalIlf> temporal;
  std::unique_ptr<ApiService> api;
  ImpatientService() {
    TimelineOptions options;
    options.busy_timeout = 200ms;
    timeline = std::make_unique<SqliteTimeline>(dir / "timeline.sqlite", options);
    const StudioCapture& c = studio();
    temporal = std::make_unique<TemporalIlf>(c.room, c.ilf, current_light_state(c.room), *timeline,
                                             small_dcp());
    api = std::make_unique<ApiService>(*temporal, ApiOptions{});
  }
  ~ImpatientService() {
    api.reset();
    temporal.reset();
  }
  httplib::Client client() const {
    httplib::Client c("127.0.0.1", api->port());
    c.set_read_timeout(30, 0);
    return c;
  }
};

TEST(ApiTimeline, ALockedDatabaseAnswers503AndWritingRecoversWithoutARestart) {
  ImpatientService s;
  auto c = s.client();
  ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("spot", 0.25))->status, 202);
  {
    tilf::test::SqliteLock lock(s.dir / "timeline.sqlite");
    const auto refused = post_json(c, "/v1/changes", intensity_change("spot", 0.5));
    expect_error(refused, 503, "unavailable");
    EXPECT_EQ(refused->get_header_value("Retry-After"), "1");
    const auto health = c.Get("/v1/health");
    ASSERT_EQ(health->status, 503) << health->body;
    EXPECT_EQ(body_of(health).at("timeline"), "failing");
    EXPECT_FLOAT_EQ(spot_intensity(c), 0.25f);  // the refused change is nowhere
    EXPECT_EQ(body_of(c.Get("/v1/lights")).at("event_id"), 1);
    expect_error(post_json(c, "/v1/changes", intensity_change("spot", 0.75)), 503, "unavailable");
  }
  const auto health = c.Get("/v1/health");
  ASSERT_EQ(health->status, 200) << health->body;
  EXPECT_EQ(body_of(health).at("timeline"), "ok");
  const auto stored = post_json(c, "/v1/changes", intensity_change("spot", 0.5));
  ASSERT_EQ(stored->status, 202) << stored->body;
  EXPECT_EQ(body_of(stored).at("event_id"), 2);
  EXPECT_FLOAT_EQ(spot_intensity(c), 0.5f);
  EXPECT_EQ(s.timeline->size(), 2u);
}

}  // namespace
}  // namespace tilf::server::test
