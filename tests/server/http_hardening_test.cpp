// The transport against hostile clients (issue 18: bounded requests, slow clients, browser
// rules, cheap requests that cost a lot, metrics labels): raw sockets on loopback against the
// in-process service, and the framing rules on their own.
#include <algorithm>
#include <tilf/server/request_head.hpp>

#include "../../server/src/prometheus.hpp"
#include "api_fixture.hpp"
#include "raw_http.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;
using Clock = std::chrono::steady_clock;

// ---- framing, on its own ---------------------------------------------------------------

TEST(RequestFraming, HeadWithinLimitsIsParsed) {
  const HeadScan s = scan_request_head(
      "POST /v1/changes?x=1 HTTP/1.1\r\nHost: a\r\nContent-Length: 12\r\n\r\n{\"lights\"", {});
  ASSERT_EQ(s.state, HeadScan::State::Complete);
  EXPECT_EQ(s.head.method, "POST");
  EXPECT_EQ(s.head.path(), "/v1/changes");
  EXPECT_EQ(s.head.content_length, 12u);
  EXPECT_EQ(*s.head.header("host"), "a");
}

TEST(RequestFraming, OversizedOrAmbiguousHeadsAreRefused) {
  const FramingLimits limits{256, 4, 1024};
  const auto status = [&](const std::string& bytes) {
    const HeadScan s = scan_request_head(bytes, limits);
    return s.state == HeadScan::State::Refused ? s.refusal.status : 0;
  };
  EXPECT_EQ(status("GET / HTTP/1.1\r\nX: " + std::string(300, 'a')), 431);  // no end yet
  EXPECT_EQ(status("GET / HTTP/1.1\r\nA: 1\r\nB: 1\r\nC: 1\r\nD: 1\r\nE: 1\r\nF: 1\r\n"), 431);
  EXPECT_EQ(status("GET / HTTP/1.1\nHost: a\n\n"), 400);  // bare LF
  EXPECT_EQ(status("GET / HTTP/1.1\r\nContent-Length: 5\r\nContent-Length: 6\r\n\r\n"), 400);
  EXPECT_EQ(status("POST / HTTP/1.1\r\nContent-Length: 5\r\nTransfer-Encoding: chunked\r\n\r\n"),
            400);
  EXPECT_EQ(status("POST / HTTP/1.1\r\nTransfer-Encoding: gzip, chunked\r\n\r\n"), 501);
  EXPECT_EQ(status("GET / HTTP/1.1\r\nX: a\r\n b\r\n\r\n"), 400);  // folded
  EXPECT_EQ(status("GET / HTTP/2.0\r\n\r\n"), 505);
  EXPECT_EQ(status("GET / HTTP/1.1\r\nRange: bytes=0-1,3-4\r\n\r\n"), 416);
  EXPECT_EQ(status("GET / HTTP/1.1\r\nX: 1\r\n"), 0);  // incomplete, within limits
}

TEST(RequestFraming, BodiesNeedALengthWithinTheLimit) {
  const FramingLimits limits{16384, 100, 1000};
  const auto head = [&](const std::string& bytes) { return scan_request_head(bytes, limits).head; };
  EXPECT_EQ(check_body_framing(head("POST /v1/changes HTTP/1.1\r\n\r\n"), limits)->status, 411);
  EXPECT_EQ(
      check_body_framing(head("POST / HTTP/1.1\r\nContent-Length: 1001\r\n\r\n"), limits)->status,
      413);
  EXPECT_FALSE(check_body_framing(head("POST / HTTP/1.1\r\nContent-Length: 1000\r\n\r\n"), limits));
  EXPECT_FALSE(check_body_framing(head("GET / HTTP/1.1\r\n\r\n"), limits));
}

TEST(RequestFraming, ChunkedBodiesCountDecodedBytesAsTheyArrive) {
  ChunkedBody body(10);
  std::string wire = "4\r\nabcd\r\n";
  EXPECT_EQ(body.feed(wire), ChunkedBody::State::Incomplete);
  wire += "6;ext=1\r\nefghij\r\n0\r\n";
  EXPECT_EQ(body.feed(wire), ChunkedBody::State::Incomplete);
  wire += "\r\n";
  ASSERT_EQ(body.feed(wire), ChunkedBody::State::Complete);
  EXPECT_EQ(body.decoded_bytes(), 10u);
  EXPECT_EQ(body.framed_bytes(), wire.size());

  ChunkedBody over(10);
  EXPECT_EQ(over.feed("8\r\n12345678\r\n8\r\n"), ChunkedBody::State::Refused);
  EXPECT_EQ(over.refusal().status, 413);
  ChunkedBody huge(10);
  EXPECT_EQ(huge.feed("ffffffffffffffffff\r\n"), ChunkedBody::State::Refused);
  ChunkedBody signed_size(10);
  EXPECT_EQ(signed_size.feed("-1\r\n"), ChunkedBody::State::Refused);
  ChunkedBody trailer(10);
  EXPECT_EQ(trailer.feed("0\r\nX: 1\r\n\r\n"), ChunkedBody::State::Refused);
}

TEST(PrometheusTextFormat, LabelValuesAreEscaped) {
  PrometheusText out;
  out.family("m", "counter", "help");
  out.sample("m", {{"route", "a\"b\\c\nd"}}, 1);
  EXPECT_EQ(out.str(), "# HELP m help\n# TYPE m counter\nm{route=\"a\\\"b\\\\c\\nd\"} 1\n");
}

// One service with the default options, shared by the tests that need no other.
class HttpDefaults : public testing::Test {
 protected:
  static void SetUpTestSuite() { svc_ = std::make_unique<Service>("hardening-defaults"); }
  static void TearDownTestSuite() { svc_.reset(); }
  static Service& svc() { return *svc_; }
  static std::int64_t events() { return svc_->temporal->stats().events; }

 private:
  static inline std::unique_ptr<Service> svc_;
};

// ---- point 1: bounded requests -----------------------------------------------------------

TEST(HttpHardening, ChunkedBodiesHeadersAndUnframedPostsAreBounded) {
  ApiOptions options;
  options.http.max_body_bytes = 4096;
  options.http.max_header_bytes = 8192;
  options.http.max_headers = 50;
  Service svc("hardening-bounds", options);
  const int port = svc.api->port();
  const std::string post =
      "POST /v1/changes HTTP/1.1\r\n" + host_header(port) + "Content-Type: application/json\r\n";

  // A chunked body past the limit: refused while it arrives, not buffered whole.
  {
    const UniqueFd fd = connect_to(port);
    ASSERT_TRUE(send_all(fd.get(), post + "Transfer-Encoding: chunked\r\n\r\n"));
    const std::string chunk = "400\r\n" + std::string(1024, ' ') + "\r\n";
    bool sent_all = true;
    for (int i = 0; i < 200 && sent_all; ++i)  // 200 KB, the server stops reading at 4 KB
      sent_all = send_all(fd.get(), chunk);
    const std::string a = read_all(fd.get());
    EXPECT_EQ(status_of(a), 413) << a;
    EXPECT_NE(a.find("payload_too_large"), std::string::npos);
  }
  // A POST with neither Content-Length nor chunking.
  EXPECT_EQ(raw_status(port, post + "\r\n{}"), 411);
  // 10 KB of headers, and 60 header lines.
  EXPECT_EQ(raw_status(port, "GET /v1/health HTTP/1.1\r\n" + host_header(port) +
                                 "X-Big: " + std::string(10000, 'a') + "\r\n\r\n"),
            431);
  std::string many = "GET /v1/health HTTP/1.1\r\n" + host_header(port);
  for (int i = 0; i < 60; ++i)
    many += "X-" + std::to_string(i) + ": 1\r\n";
  EXPECT_EQ(raw_status(port, many + "\r\n"), 431);
  // A chunked body within the limit is accepted like any other.
  const std::string change = intensity_change("spot", 0.5);
  char size[16];
  std::snprintf(size, sizeof size, "%zx", change.size());
  std::string answer;
  EXPECT_EQ(raw_status(port,
                       post + "Transfer-Encoding: chunked\r\nConnection: close\r\n\r\n" + size +
                           "\r\n" + change + "\r\n0\r\n\r\n",
                       &answer),
            202)
      << answer.substr(answer.find("\r\n\r\n"));
  // Nothing refused reached the timeline.
  EXPECT_EQ(svc.temporal->stats().events, 1);
  EXPECT_GE(svc.api->transport().refused.at("payload_too_large"), 1u);
  EXPECT_GE(svc.api->transport().refused.at("header_too_large"), 2u);
  EXPECT_GE(svc.api->transport().refused.at("length_required"), 1u);
}

TEST(HttpHardening, TheTokenIsCheckedBeforeTheBodyIsRead) {
  ApiOptions options;
  options.token = "0123456789abcdef-token";
  Service svc("hardening-token", options);
  const int port = svc.api->port();
  const UniqueFd fd = connect_to(port);
  // Announces 60000 bytes and sends none: the refusal comes from the head alone.
  const auto t0 = Clock::now();
  ASSERT_TRUE(send_all(fd.get(), "POST /v1/changes HTTP/1.1\r\n" + host_header(port) +
                                     "Content-Type: application/json\r\n"
                                     "Content-Length: 60000\r\n\r\n"));
  const std::string a = read_all(fd.get(), 3000ms);
  EXPECT_EQ(status_of(a), 401) << a;
  EXPECT_LT(Clock::now() - t0, 2000ms);
  // The scheme is case-insensitive.
  httplib::Client c = svc.client();
  const auto r = post_json(c, "/v1/changes", intensity_change("spot", 0.5),
                           {{"Authorization", "bEaReR 0123456789abcdef-token"}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
}

// ---- point 3: slow clients ---------------------------------------------------------------

TEST(HttpHardening, SlowClientsDoNotLockOthersOut) {
  ApiOptions options;
  options.http.request_timeout = 20s;  // the slow clients stay for the whole test
  options.http.max_connections = 400;
  Service svc("hardening-slow", options);
  const int port = svc.api->port();
  // 200 connections from 20 loopback addresses, each sending a header byte now and then.
  std::vector<UniqueFd> slow;
  for (int i = 0; i < 200; ++i) {
    UniqueFd fd = connect_to(port, "127.0.1." + std::to_string(1 + i % 20));
    ASSERT_TRUE(fd) << i;
    ASSERT_TRUE(send_all(fd.get(), "GET /v1/health HTTP/1.1\r\nX-Slow: "));
    slow.push_back(std::move(fd));
  }
  for (const auto end = Clock::now() + 5s; svc.api->transport().open < 200 && Clock::now() < end;)
    std::this_thread::sleep_for(20ms);
  {
    const TransportStats t = svc.api->transport();
    ASSERT_EQ(t.open, 200u) << "accepted " << t.connections << ", refused "
                            << nlohmann::json(t.refused).dump();
  }
  httplib::Client c = svc.client();
  c.set_keep_alive(true);
  std::vector<double> ms;
  for (int i = 0; i < 60; ++i) {
    for (int k = i; k < 200; k += 60)
      send_all(slow[k].get(), "a");  // a byte from some of them between requests
    const auto t0 = Clock::now();
    const auto r = i % 3 == 2
                       ? post_json(c, "/v1/changes", intensity_change("spot", 0.2 + i * 0.01))
                       : c.Get("/v1/health");
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - t0).count());
    ASSERT_TRUE(r) << i;
    ASSERT_LT(r->status, 300) << r->body;
  }
  std::sort(ms.begin(), ms.end());
  const double p99 = ms[static_cast<std::size_t>(0.99 * static_cast<double>(ms.size() - 1))];
  std::printf("[ metric ] health/POST latency with 200 slow clients: p50 %.2f ms, p99 %.2f ms\n",
              ms[ms.size() / 2], p99);
  EXPECT_LT(p99, 100.0);
  EXPECT_EQ(svc.api->transport().open, 201u);  // the slow ones are all still open
}

TEST(HttpHardening, RequestsMustArriveWholeWithinTheDeadline) {
  ApiOptions options;
  options.http.request_timeout = 300ms;
  Service svc("hardening-deadline", options);
  const int port = svc.api->port();
  const UniqueFd fd = connect_to(port);
  const auto t0 = Clock::now();
  ASSERT_TRUE(send_all(fd.get(), "GET /v1/health HTTP/1.1\r\n"));
  std::this_thread::sleep_for(150ms);
  send_all(fd.get(), "X-A: 1\r\n");  // still trickling: the deadline counts from the first byte
  const std::string a = read_all(fd.get(), 3000ms);
  EXPECT_EQ(status_of(a), 408) << a;
  EXPECT_LT(Clock::now() - t0, 1500ms);
}

TEST(HttpHardening, ConnectionsAreCappedPerClient) {
  ApiOptions options;
  options.http.max_connections_per_client = 4;
  Service svc("hardening-caps", options);
  const int port = svc.api->port();
  std::vector<UniqueFd> held;
  for (int i = 0; i < 4; ++i)
    held.push_back(connect_to(port, "127.0.2.1"));
  std::this_thread::sleep_for(50ms);
  const UniqueFd fifth = connect_to(port, "127.0.2.1");
  const std::string a = read_all(fifth.get(), 2000ms);
  EXPECT_EQ(status_of(a), 503) << a;
  // Another address is not affected.
  EXPECT_EQ(raw_status(port, "GET /v1/health HTTP/1.1\r\n" + host_header(port) +
                                 "Connection: close\r\n\r\n"),
            200);
}

TEST(HttpHardening, StreamsHaveTheirOwnThreads) {
  ApiOptions options;
  options.max_streams = 2;
  options.http.threads = 1;
  Service svc("hardening-streams", options);
  SseReader a(svc.api->port(), {}, "/v1/timeline/stream", nullptr);
  SseReader b(svc.api->port(), {}, "/v1/timeline/stream", nullptr);
  std::this_thread::sleep_for(200ms);
  httplib::Client c = svc.client();
  const auto third = c.Get("/v1/timeline/stream");
  ASSERT_TRUE(third);
  EXPECT_EQ(third->status, 503);
  const auto health = c.Get("/v1/health");  // the one request thread is free
  ASSERT_TRUE(health);
  EXPECT_EQ(health->status, 200);
}

// ---- point 4: cross-site requests --------------------------------------------------------

TEST_F(HttpDefaults, BrowserRulesRefuseForeignPagesAndNames) {
  const int port = svc().api->port();
  const std::int64_t before = events();
  httplib::Client c = svc().client();
  const std::string change = intensity_change("spot", 0.4);
  // A form or fetch() without preflight can only send text/plain.
  auto r = c.Post("/v1/changes", change, "text/plain");
  expect_error(r, 415, "unsupported_media_type", "Content-Type");
  r = post_json(c, "/v1/changes", change, {{"Origin", "http://evil.example"}});
  expect_error(r, 403, "forbidden_origin", "Origin");
  // DNS rebinding: the page's own name in Host.
  EXPECT_EQ(raw_status(port, "GET /v1/lights HTTP/1.1\r\nHost: evil.example:" +
                                 std::to_string(port) + "\r\n\r\n"),
            421);
  EXPECT_EQ(raw_status(port, "GET /v1/lights HTTP/1.1\r\nHost: localhost:" + std::to_string(port) +
                                 "\r\nConnection: close\r\n\r\n"),
            200);
  // The same origin is fine.
  r = post_json(c, "/v1/changes", change, {{"Origin", "http://127.0.0.1:" + std::to_string(port)}});
  ASSERT_TRUE(r);
  EXPECT_EQ(r->status, 202) << r->body;
  EXPECT_EQ(events(), before + 1);
}

TEST_F(HttpDefaults, AnOpenServiceBindsOnlyLoopback) {
  TemporalIlf& temporal = *svc().temporal;
  ApiOptions options;
  options.http.host = "0.0.0.0";
  EXPECT_THROW(ApiService(temporal, options), std::invalid_argument);
  options.allow_remote_without_token = true;
  options.http.host = "127.0.0.1";  // the flag is accepted; loopback keeps the test local
  EXPECT_NO_THROW(ApiService(temporal, options));
}

// ---- point 8: cheap requests that cost a lot ---------------------------------------------

TEST(HttpHardening, ExpensiveReadsAreBoundedCancelledAndProtectable) {
  ApiOptions options = with_objects();
  options.frames.max_renders = 1;
  options.frames.render_queue = 0;
  options.token = "0123456789abcdef-token";
  options.protect_reads = true;
  Service svc("hardening-reads", options);
  const int port = svc.api->port();
  httplib::Client c = svc.client();
  const httplib::Headers auth = {{"Authorization", "Bearer 0123456789abcdef-token"}};
  // --protect-reads: frames and slices need the token, other reads do not.
  expect_error(c.Get("/v1/frames?width=8&height=8"), 401, "unauthorized", "Authorization");
  EXPECT_EQ(c.Get("/v1/lights")->status, 200);
  // HEAD answers without rendering.
  const auto head = c.Head("/v1/frames?width=64&height=64", auth);
  ASSERT_TRUE(head);
  EXPECT_EQ(head->status, 200);
  EXPECT_EQ(svc.api->frames().stats().frames, 0u);
  // Many ranges are refused.
  const auto ranged = c.Get("/v1/openapi.json", {{"Range", "bytes=0-1,2-3,4-5"}});
  ASSERT_TRUE(ranged);
  EXPECT_EQ(ranged->status, 416);
  // Slices share the frames' pool: with its one slot held, a slice is refused.
  {
    const RenderPool::Slot held = svc.api->frames().pool().acquire();
    expect_error(c.Get("/v1/ilf/slice?at=0,1,0&res=16x8", auth), 503, "unavailable");
  }
  const auto slice = c.Get("/v1/ilf/slice?at=0,1,0&res=16x8&format=exr", auth);
  ASSERT_TRUE(slice);
  ASSERT_EQ(slice->status, 200);
  EXPECT_EQ(slice->body.substr(0, 4), std::string("\x76\x2f\x31\x01", 4));  // EXR, in memory
  // A frame whose client leaves stops rendering.
  {
    const UniqueFd fd = connect_to(port);
    ASSERT_TRUE(send_all(fd.get(), "GET /v1/frames?width=320&height=180&spp=64 HTTP/1.1\r\n" +
                                       host_header(port) +
                                       "Authorization: Bearer 0123456789abcdef-token\r\n\r\n"));
    std::this_thread::sleep_for(100ms);
  }
  const auto end = Clock::now() + 20s;
  while (svc.api->frames().stats().cancelled == 0 && Clock::now() < end)
    std::this_thread::sleep_for(10ms);
  EXPECT_EQ(svc.api->frames().stats().cancelled, 1u);
  EXPECT_EQ(svc.api->frames().stats().frames, 0u);
}

// ---- point 12: retries --------------------------------------------------------------------

TEST_F(HttpDefaults, ARetryWithTheSameIdempotencyKeyGetsTheFirstAnswer) {
  httplib::Client c = svc().client();
  const std::int64_t before = events();
  const std::string change = intensity_change("spot", 0.3);
  const auto first = post_json(c, "/v1/changes", change, {{"Idempotency-Key", "retry-1"}});
  ASSERT_TRUE(first);
  ASSERT_EQ(first->status, 202) << first->body;
  const auto again = post_json(c, "/v1/changes", change, {{"Idempotency-Key", "retry-1"}});
  ASSERT_TRUE(again);
  EXPECT_EQ(again->status, 202);
  EXPECT_EQ(again->body, first->body);
  EXPECT_EQ(again->get_header_value("Idempotent-Replayed"), "true");
  EXPECT_EQ(events(), before + 1);
  expect_error(
      post_json(c, "/v1/changes", intensity_change("spot", 0.9), {{"Idempotency-Key", "retry-1"}}),
      422, "idempotency_key_reused", "Idempotency-Key");
  expect_error(post_json(c, "/v1/changes", change, {{"Idempotency-Key", std::string(129, 'k')}}),
               400, "invalid", "Idempotency-Key");
  // A refused change does not use its key up.
  expect_error(
      post_json(c, "/v1/changes", intensity_change("nope", 0.5), {{"Idempotency-Key", "retry-2"}}),
      400, "unknown_light");
  const auto later =
      post_json(c, "/v1/changes", intensity_change("spot", 0.7), {{"Idempotency-Key", "retry-2"}});
  ASSERT_TRUE(later);
  EXPECT_EQ(later->status, 202) << later->body;
  EXPECT_EQ(events(), before + 2);
}

// The token file: refused when short, a warning when others may read it.
TEST(HttpHardening, TokenFilesMustBeLongAndShouldBePrivate) {
  const auto dir = temp_dir("hardening-token-file");
  const auto run = [&](const std::string& token, std::filesystem::perms perms) {
    const auto file = dir / "token";
    std::ofstream(file) << token << "\n";
    std::filesystem::permissions(file, perms);
    // The token is read before the ILF: any file does for --ilf here.
    const std::string cmd = std::string(TILF_EXE) + " serve --ilf " + file.string() +
                            " --token-file " + file.string() + " 2>" + (dir / "err").string();
    const int rc = std::system(cmd.c_str());
    std::ifstream in(dir / "err");
    return std::make_pair(rc, std::string(std::istreambuf_iterator<char>(in), {}));
  };
  using std::filesystem::perms;
  const auto [short_rc, short_err] = run("short-token", perms::owner_read | perms::owner_write);
  EXPECT_NE(short_rc, 0);
  EXPECT_NE(short_err.find("at least 16 bytes"), std::string::npos) << short_err;
  const auto [open_rc, open_err] =
      run("0123456789abcdef-long", perms::owner_read | perms::owner_write | perms::others_read);
  EXPECT_NE(open_rc, 0);  // the file is no ILF
  EXPECT_NE(open_err.find("readable by other users"), std::string::npos) << open_err;
  const auto [private_rc, private_err] =
      run("0123456789abcdef-long", perms::owner_read | perms::owner_write);
  EXPECT_EQ(private_err.find("readable by other users"), std::string::npos) << private_err;
}

// ---- point 11: metrics labels ------------------------------------------------------------

TEST_F(HttpDefaults, UnknownMethodsShareOneMetricsSeries) {
  const int port = svc().api->port();
  // httplib answers methods it does not know with 400.
  for (const char* method : {"FOO", "BAR", "BAZ"}) {
    EXPECT_EQ(raw_status(port, std::string(method) + " /v1/health HTTP/1.1\r\n" +
                                   host_header(port) + "Connection: close\r\n\r\n"),
              400);
  }
  EXPECT_EQ(raw_status(port, "G\"ET /v1/health HTTP/1.1\r\n" + host_header(port) + "\r\n"), 400);
  httplib::Client c = svc().client();
  const std::string text = c.Get("/v1/metrics")->body;
  EXPECT_EQ(text.find("FOO"), std::string::npos);
  EXPECT_NE(
      text.find("tilf_http_requests_total{method=\"other\",route=\"unmatched\",status=\"400\"} 3"),
      std::string::npos)
      << text;
  EXPECT_NE(text.find("tilf_http_refused_total{code=\"bad_request\"}"), std::string::npos);
}

TEST_F(HttpDefaults, RawRequestsGoThroughTheWholeTransportInProcess) {
  Service& s = svc();
  const std::string a = s.api->handle_raw("GET /v1/health HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_EQ(status_of(a), 200) << a;
  EXPECT_EQ(status_of(s.api->handle_raw("POST /v1/changes HTTP/1.1\r\nHost: x\r\n\r\n")), 411);
  EXPECT_EQ(status_of(s.api->handle_raw("garbage\r\n\r\n")), 400);
}

}  // namespace
}  // namespace tilf::server::test
