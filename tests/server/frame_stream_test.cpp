// GET /v1/frames/stream (progressive frames as multipart/x-mixed-replace) and the camera poses
// that a viewer's orbit sends on both frame routes.
#include <algorithm>
#include <chrono>
#include <mutex>

#include "api_fixture.hpp"

namespace tilf::server::test {
namespace {

using namespace std::chrono_literals;

struct Part {
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
};

// Reads a multipart/x-mixed-replace answer on its own thread until `until` holds for the parts
// read so far (the client then leaves) or the server ends it.
class PartReader {
 public:
  PartReader(int port, std::string path, std::function<bool(const std::vector<Part>&)> until)
      : until_(std::move(until)) {
    thread_ = std::thread([this, port, path = std::move(path)] {
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(60, 0);
      const auto r = c.Get(path.c_str(), [&](const char* data, std::size_t n) {
        const std::lock_guard lock(mutex_);
        buffer_.append(data, n);
        parse();
        return !(until_ && until_(parts_));
      });
      const std::lock_guard lock(mutex_);
      status_ = r ? r->status : -1;
      if (r) content_type_ = r->get_header_value("Content-Type");
      ended_ = true;
    });
  }
  ~PartReader() {
    if (thread_.joinable()) thread_.join();
  }
  void join() { thread_.join(); }
  std::vector<Part> parts() const {
    const std::lock_guard lock(mutex_);
    return parts_;
  }
  bool wait_for(const std::function<bool(const std::vector<Part>&)>& condition,
                std::chrono::milliseconds timeout) const {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      {
        const std::lock_guard lock(mutex_);
        if (condition(parts_)) return true;
      }
      std::this_thread::sleep_for(5ms);
    }
    return false;
  }
  int status() const {
    const std::lock_guard lock(mutex_);
    return status_;
  }

 private:
  // "--tilf-frame\r\nHeaders\r\n\r\n<Content-Length bytes>\r\n", repeated.
  void parse() {
    for (;;) {
      const auto head_end = buffer_.find("\r\n\r\n");
      if (head_end == std::string::npos) return;
      Part part;
      std::istringstream head(buffer_.substr(0, head_end));
      std::string line;
      std::getline(head, line);
      EXPECT_EQ(line, "--tilf-frame\r");
      while (std::getline(head, line)) {
        if (!line.empty() && line.back() == '\r') line.pop_back();
        const auto colon = line.find(':');
        if (colon == std::string::npos) continue;
        std::string name = line.substr(0, colon);
        std::transform(name.begin(), name.end(), name.begin(), ::tolower);
        part.headers[name] = line.substr(line.find_first_not_of(' ', colon + 1));
      }
      const std::size_t length = std::stoul(part.headers.at("content-length"));
      if (buffer_.size() < head_end + 4 + length + 2) return;
      part.body = buffer_.substr(head_end + 4, length);
      EXPECT_EQ(buffer_.substr(head_end + 4 + length, 2), "\r\n");
      buffer_.erase(0, head_end + 4 + length + 2);
      parts_.push_back(std::move(part));
    }
  }

  std::function<bool(const std::vector<Part>&)> until_;
  mutable std::mutex mutex_;
  std::string buffer_;
  std::vector<Part> parts_;
  int status_ = 0;
  std::string content_type_;
  bool ended_ = false;
  std::thread thread_;
};

Image png_of(const Part& p) {
  return decode_png(std::vector<unsigned char>(p.body.begin(), p.body.end()));
}

TEST(FrameStream, RefinesToTheFrameOfTheSameSamplesAndEndsAtAPastTime) {
  Service s("stream-past", with_objects());
  auto c = s.client();
  // t = 0 is before the change's time: no later event can reach it.
  ASSERT_EQ(post_json(c, "/v1/changes", intensity_change("spot", 0.5))->status, 202);
  const std::string frame = "camera=closeup&width=32&height=24&t=0";
  PartReader reader(s.api->port(), "/v1/frames/stream?" + frame + "&spp=4&format=png", {});
  reader.join();  // t is before every event: the stream ends once refined
  EXPECT_EQ(reader.status(), 200);
  const std::vector<Part> parts = reader.parts();
  ASSERT_GE(parts.size(), 3u);
  std::vector<int> samples;
  for (const Part& p : parts) {
    samples.push_back(std::stoi(p.headers.at("x-tilf-samples")));
    EXPECT_EQ(p.headers.at("content-type"), "image/png");
    EXPECT_EQ(p.headers.at("x-tilf-version"), "0");
  }
  EXPECT_TRUE(std::is_sorted(samples.begin(), samples.end()));
  EXPECT_EQ(samples.front(), 1);
  EXPECT_EQ(samples.back(), 4);
  // Each refinement is the frame of that many samples, byte for byte.
  const auto four = c.Get(("/v1/frames?" + frame + "&spp=4").c_str());
  ASSERT_EQ(four->status, 200) << four->body;
  EXPECT_EQ(parts.back().body, four->body);
  EXPECT_EQ(parts.front().body, c.Get(("/v1/frames?" + frame + "&spp=1").c_str())->body);
  EXPECT_NE(parts.front().body, parts.back().body);  // it did refine
  EXPECT_EQ(png_of(parts.back()).width, 32);
  EXPECT_GE(metric(c, "tilf_frame_refinement_passes_total"), 3.0);
  EXPECT_EQ(metric(c, "tilf_sse_clients"), 0.0);  // its stream slot is given back
}

TEST(FrameStream, RestartsWhenTheLightsChangeAndStopsWhenTheClientLeaves) {
  Service s("stream-live", with_objects());
  auto c = s.client();
  // Live (no t), JPEG: the first refinement, then a change: the stream starts again from one
  // sample at the new version. The reader leaves once it has seen that.
  const auto restarted = [](const std::vector<Part>& parts) {
    return !parts.empty() && parts.back().headers.at("x-tilf-version") != "0";
  };
  PartReader reader(s.api->port(), "/v1/frames/stream?camera=closeup&width=32&height=24&spp=64",
                    restarted);
  ASSERT_TRUE(reader.wait_for([](const std::vector<Part>& p) { return !p.empty(); }, 30s));
  const auto posted = post_json(c, "/v1/changes", intensity_change("spot", 0.25));
  ASSERT_EQ(posted->status, 202) << posted->body;
  reader.join();
  const std::vector<Part> parts = reader.parts();
  EXPECT_EQ(parts.front().headers.at("content-type"), "image/jpeg");
  EXPECT_EQ(parts.front().headers.at("x-tilf-version"), "0");
  EXPECT_EQ(parts.back().headers.at("x-tilf-version"), "1");
  EXPECT_EQ(parts.back().headers.at("x-tilf-samples"), "1");  // started again
  // The client has gone: the stream ends within a pass and stops rendering.
  const auto gone = [&] { return metric(c, "tilf_sse_clients") == 0.0; };
  for (int i = 0; i < 200 && !gone(); ++i)
    std::this_thread::sleep_for(10ms);
  EXPECT_TRUE(gone());
  const double passes = metric(c, "tilf_frame_refinement_passes_total");
  std::this_thread::sleep_for(300ms);
  EXPECT_EQ(metric(c, "tilf_frame_refinement_passes_total"), passes);
}

TEST(FrameStream, BadParametersAreRefusedByName) {
  Service s("stream-bad", with_objects());
  auto c = s.client();
  const std::string base = "/v1/frames/stream?width=16&height=16";
  expect_error(c.Get((base + "&format=exr").c_str()), 400, "invalid", "format");
  expect_error(c.Get((base + "&spp=0").c_str()), 400, "invalid", "spp");
  expect_error(c.Get((base + "&spp=65").c_str()), 400, "invalid", "spp");
  expect_error(c.Get((base + "&camera=nope").c_str()), 400, "invalid", "camera");
  expect_error(c.Get((base + "&t=nan").c_str()), 400, "invalid", "t");
  // The moved camera's parameters, on both frame routes.
  for (const std::string route : {"/v1/frames?width=16&height=16", base.c_str()}) {
    expect_error(c.Get((route + "&eye=0,1,2").c_str()), 400, "invalid", "target");
    expect_error(c.Get((route + "&target=0,1,2").c_str()), 400, "invalid", "eye");
    expect_error(c.Get((route + "&eye=0,1,2&target=0,1,2").c_str()), 400, "invalid", "target");
    expect_error(c.Get((route + "&eye=0,1,inf&target=0,1,0").c_str()), 400, "invalid", "eye");
    expect_error(c.Get((route + "&eye=0,1,1e300&target=0,1,0").c_str()), 400, "invalid", "eye");
    expect_error(c.Get((route + "&eye=0,1,2&target=0,1").c_str()), 400, "invalid", "target");
    expect_error(c.Get((route + "&eye=0,1,2&target=0,1,0&fov=0").c_str()), 400, "invalid", "fov");
    expect_error(c.Get((route + "&eye=0,1,2&target=0,1,0&fov=180").c_str()), 400, "invalid", "fov");
    expect_error(c.Get((route + "&fov=40").c_str()), 400, "invalid", "fov");
  }
  EXPECT_EQ(metric(c, "tilf_frame_refinement_passes_total"), 0.0);
}

TEST(FrameStream, AMovedCameraRendersItsOwnViewDeterministically) {
  Service s("stream-pose", with_objects());
  auto c = s.client();
  const nlohmann::json frames = body_of(c.Get("/v1/scene")).at("frames");
  const nlohmann::json& view = frames.at("views").at("closeup");
  ASSERT_EQ(view.at("eye").size(), 3u);
  ASSERT_EQ(frames.at("orbit_centre").size(), 3u);
  const auto text = [](const nlohmann::json& v) {
    return seconds_text(v[0]) + "," + seconds_text(v[1]) + "," + seconds_text(v[2]);
  };
  const std::string base = "/v1/frames?camera=closeup&width=32&height=24&spp=1";
  const std::string named = c.Get(base.c_str())->body;
  // The scene's view of the camera, sent back as a pose, is that camera (it has no roll).
  const std::string same = "&eye=" + text(view.at("eye")) + "&target=" + text(view.at("target"));
  const Image a = png_image(c.Get((base + same).c_str()));
  const Image b = png_image(c.Get(base.c_str()));
  ASSERT_EQ(a.pixels.size(), b.pixels.size());
  double diff = 0.0;
  for (std::size_t i = 0; i < a.pixels.size(); ++i)
    diff += std::abs(a.pixels[i].r - b.pixels[i].r) + std::abs(a.pixels[i].g - b.pixels[i].g);
  EXPECT_LT(diff / static_cast<double>(a.pixels.size()), 0.01);
  // Orbited to the other side of the objects: another image, the same one twice.
  const nlohmann::json& centre = frames.at("orbit_centre");
  const nlohmann::json behind = {2.0 * centre[0].get<double>() - view.at("eye")[0].get<double>(),
                                 view.at("eye")[1].get<double>(),
                                 2.0 * centre[2].get<double>() - view.at("eye")[2].get<double>()};
  const std::string orbit = base + "&eye=" + text(behind) + "&target=" + text(centre) + "&fov=50";
  const auto moved = c.Get(orbit.c_str());
  ASSERT_EQ(moved->status, 200) << moved->body;
  EXPECT_NE(moved->body, named);
  EXPECT_EQ(c.Get(orbit.c_str())->body, moved->body);
}

}  // namespace
}  // namespace tilf::server::test
