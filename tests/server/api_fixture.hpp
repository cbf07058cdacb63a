#pragma once
// What the HTTP tests share: a small studio ILF (2×1×2 probes of 32×16 at 8 spp, face and
// direction resolution 8: built in about a second), a service on it over a real SQLite file,
// and HTTP helpers (plain requests and an SSE reader) on 127.0.0.1.
#include <gtest/gtest.h>
#include <httplib.h>
#include <tilf/render/image_io.hpp>
#include <tilf/server/api_service.hpp>
#include <tilf/server/sqlite_timeline.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <atomic>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "studio_capture.hpp"

namespace tilf::server::test {

inline TemporalIlfOptions small_dcp() {
  TemporalIlfOptions o;
  o.dcp.upoints = 512;
  return o;
}

inline std::filesystem::path temp_dir(const std::string& name) {
  const std::filesystem::path dir = std::filesystem::path(testing::TempDir()) / ("tilf-" + name);
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

// Timeline (SQLite in a temp dir) + TemporalIlf + ApiService on an ephemeral loopback port.
struct Service {
  std::filesystem::path dir;
  std::unique_ptr<Timeline> timeline;
  std::unique_ptr<TemporalIlf> temporal;
  std::unique_ptr<ApiService> api;

  explicit Service(const std::string& name, ApiOptions options = {},
                   std::optional<std::filesystem::path> db = std::nullopt)
      : dir(db ? db->parent_path() : temp_dir(name)) {
    // Idle streams wake up this often, so that readers notice their stop quickly.
    options.heartbeat = std::min(options.heartbeat, std::chrono::milliseconds(250));
    const StudioCapture& c = studio();
    timeline = std::make_unique<SqliteTimeline>(db.value_or(dir / "timeline.sqlite"));
    temporal = std::make_unique<TemporalIlf>(c.room, c.ilf, current_light_state(c.room), *timeline,
                                             small_dcp());
    api = std::make_unique<ApiService>(*temporal, options);
  }
  ~Service() {
    api.reset();  // before what it serves
    temporal.reset();
  }

  httplib::Client client() const {
    httplib::Client c("127.0.0.1", api->port());
    c.set_tcp_nodelay(true);
    c.set_read_timeout(30, 0);
    return c;
  }
};

// Frames: the studio's objects, and frame answers decoded.
inline const std::filesystem::path kObjects = kRoot / "deploy/scenes/studio/objects.json";

inline ApiOptions with_objects(ApiOptions options = {}) {
  options.frames.objects = kObjects;
  return options;
}

// A PNG answer decoded (render's decode_png: OpenCV's imdecode, then the inverse sRGB curve).
inline Image png_image(const httplib::Result& r) {
  return decode_png(std::vector<unsigned char>(r->body.begin(), r->body.end()));
}

// EXR bytes decoded (OpenEXR reads files, so they go through path).
inline Image exr_image(const std::string& bytes, const std::filesystem::path& path) {
  std::ofstream(path, std::ios::binary) << bytes;
  return read_exr(path);
}
inline Image exr_image(const httplib::Result& r, const std::filesystem::path& dir) {
  static std::atomic<int> n{0};
  return exr_image(r->body, dir / ("frame-" + std::to_string(n++) + ".exr"));
}

// A time in seconds as a query value, to the nanosecond (std::to_string stops at µs).
inline std::string seconds_text(double t) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.17g", t);
  return buf;
}

inline nlohmann::json body_of(const httplib::Result& r) {
  if (!r) return nullptr;
  return nlohmann::json::parse(r->body, nullptr, false);
}

inline httplib::Result post_json(httplib::Client& c, const std::string& path,
                                 const std::string& body, const httplib::Headers& headers = {}) {
  return c.Post(path.c_str(), headers, body, "application/json");
}

// Expects the one error shape with the given status, code and (if given) field.
inline void expect_error(const httplib::Result& r, int status, const std::string& code,
                         const std::optional<std::string>& field = std::nullopt) {
  ASSERT_TRUE(r) << httplib::to_string(r.error());
  EXPECT_EQ(r->status, status) << r->body;
  const nlohmann::json j = nlohmann::json::parse(r->body, nullptr, false);
  ASSERT_TRUE(j.is_object() && j.contains("error")) << r->body;
  const nlohmann::json& e = j.at("error");
  EXPECT_EQ(e.at("code"), code) << r->body;
  EXPECT_TRUE(e.at("message").is_string() && !e.at("message").get<std::string>().empty());
  ASSERT_TRUE(e.contains("field")) << r->body;
  // "" stands for a null field (the document as a whole).
  if (field) {
    EXPECT_EQ(e.at("field"), field->empty() ? nlohmann::json(nullptr) : nlohmann::json(*field))
        << r->body;
  }
}

// One value of the Prometheus text ("name value" on its own line).
inline double metric(const std::string& text, const std::string& name) {
  const std::string needle = "\n" + name + " ";
  const auto at = text.find(needle);
  if (at == std::string::npos) {
    ADD_FAILURE() << "no metric " << name;
    return -1.0;
  }
  return std::stod(text.substr(at + needle.size()));
}

inline double metric(httplib::Client& c, const std::string& name) {
  return metric(c.Get("/v1/metrics")->body, name);
}

inline std::string intensity_change(const std::string& light, double intensity) {
  return nlohmann::json{{"lights", {{{"id", light}, {"intensity", intensity}}}}}.dump();
}

struct SseEvent {
  std::string id, event, data;
};

// Reads an SSE stream on its own thread until until(events) is true, the server ends the
// stream, or stop() is called.
class SseReader {
 public:
  SseReader(int port, httplib::Headers headers, std::string path,
            std::function<bool(const std::vector<SseEvent>&)> until)
      : until_(std::move(until)) {
    thread_ = std::thread([this, port, headers = std::move(headers), path = std::move(path)] {
      httplib::Client c("127.0.0.1", port);
      c.set_read_timeout(60, 0);
      const auto r = c.Get(path.c_str(), headers, [&](const char* data, std::size_t n) {
        const std::lock_guard lock(mutex_);
        buffer_.append(data, n);
        parse();
        return !stop_ && !(until_ && until_(events_));
      });
      const std::lock_guard lock(mutex_);
      status_ = r ? r->status : -1;
      ended_ = true;
    });
  }
  ~SseReader() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }
  // Waits for the reader to end (its condition met or the stream closed).
  bool wait(std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      {
        const std::lock_guard lock(mutex_);
        if (ended_) break;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    const std::lock_guard lock(mutex_);
    return ended_;
  }
  std::vector<SseEvent> events() const {
    const std::lock_guard lock(mutex_);
    return events_;
  }
  std::size_t count() const {
    const std::lock_guard lock(mutex_);
    return events_.size();
  }
  int status() const {
    const std::lock_guard lock(mutex_);
    return status_;
  }
  void stop() { stop_ = true; }

 private:
  void parse() {
    for (auto end = buffer_.find("\n\n"); end != std::string::npos; end = buffer_.find("\n\n")) {
      const std::string block = buffer_.substr(0, end);
      buffer_.erase(0, end + 2);
      SseEvent ev;
      std::size_t at = 0;
      while (at <= block.size()) {
        const auto nl = block.find('\n', at);
        const std::string line = block.substr(at, nl == std::string::npos ? nl : nl - at);
        at = nl == std::string::npos ? block.size() + 1 : nl + 1;
        const auto colon = line.find(':');
        if (colon == 0 || colon == std::string::npos) continue;  // comment or bare field
        std::string value = line.substr(colon + 1);
        if (!value.empty() && value.front() == ' ') value.erase(0, 1);
        const std::string field = line.substr(0, colon);
        if (field == "id") ev.id = value;
        if (field == "event") ev.event = value;
        if (field == "data") ev.data += value;
      }
      if (!ev.event.empty() || !ev.data.empty()) events_.push_back(std::move(ev));
    }
  }

  std::function<bool(const std::vector<SseEvent>&)> until_;
  mutable std::mutex mutex_;
  std::string buffer_;
  std::vector<SseEvent> events_;
  std::atomic<bool> stop_{false};
  bool ended_ = false;
  int status_ = 0;
  std::thread thread_;
};

inline std::vector<std::int64_t> change_ids(const std::vector<SseEvent>& events) {
  std::vector<std::int64_t> ids;
  for (const SseEvent& e : events) {
    if (e.event == "change") ids.push_back(std::stoll(e.id));
  }
  return ids;
}

}  // namespace tilf::server::test
