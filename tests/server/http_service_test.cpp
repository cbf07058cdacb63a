#include <gtest/gtest.h>
#include <httplib.h>
#include <tilf/server/http_service.hpp>

#include <nlohmann/json.hpp>

namespace tilf::server {
namespace {

TEST(HttpService, AnswersHealthOnAnEphemeralLoopbackPort) {
  HttpService service(HttpOptions{});
  ASSERT_GT(service.port(), 0);
  httplib::Client client("127.0.0.1", service.port());
  const auto res = client.Get("/v1/health");
  ASSERT_TRUE(res) << httplib::to_string(res.error());
  EXPECT_EQ(res->status, 200);
  const auto body = nlohmann::json::parse(res->body);
  EXPECT_EQ(body.at("status"), "ok");
}

TEST(HttpService, UnknownRouteGetsJsonError) {
  HttpService service(HttpOptions{});
  httplib::Client client("127.0.0.1", service.port());
  const auto res = client.Get("/v1/nothing-here");
  ASSERT_TRUE(res);
  EXPECT_EQ(res->status, 404);
  const auto body = nlohmann::json::parse(res->body);
  EXPECT_EQ(body.at("error").at("code"), "not_found");
}

TEST(HttpService, StopIsCleanAndIdempotent) {
  HttpService service(HttpOptions{});
  const int port = service.port();
  service.stop();
  service.stop();
  httplib::Client client("127.0.0.1", port);
  client.set_connection_timeout(0, 200000);
  EXPECT_FALSE(client.Get("/v1/health"));
}

}  // namespace
}  // namespace tilf::server
