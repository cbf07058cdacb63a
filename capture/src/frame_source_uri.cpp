#include <tilf/capture/frame_source_uri.hpp>

#include <algorithm>
#include <charconv>
#include <cmath>
#include <initializer_list>
#include <string_view>

#include "uri_text.hpp"

namespace tilf::capture {
namespace {

[[noreturn]] void fail(const std::string& uri, const std::string& what) {
  throw FrameSourceError(detail::printable(uri + ": " + what));
}

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

std::string percent_decode(const std::string& uri, std::string_view s, const std::string& what) {
  std::string out;
  out.reserve(s.size());
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (s[i] != '%') {
      out += s[i];
      continue;
    }
    const int hi = i + 2 < s.size() ? hex_digit(s[i + 1]) : -1;
    const int lo = i + 2 < s.size() ? hex_digit(s[i + 2]) : -1;
    if (hi < 0 || lo < 0)
      fail(uri, what + ": bad percent escape at '" + std::string(s.substr(i, 3)) + "'");
    // A C string ends at a NUL: "clip%00.mkv" would open "clip".
    if (hi == 0 && lo == 0) fail(uri, what + ": %00 (a NUL byte) is not allowed");
    out += static_cast<char>(hi * 16 + lo);
    i += 2;
  }
  return out;
}

// The options of one scheme: every key must be known, each read at most once.
class Params {
 public:
  Params(const FrameSourceUri& uri, std::initializer_list<const char*> known) : uri_(uri) {
    for (const auto& param : uri.params) {
      const std::string& key = param.first;  // a named reference: clang 14 cannot capture bindings
      if (std::find_if(known.begin(), known.end(), [&](const char* k) { return key == k; }) ==
          known.end()) {
        std::string list;
        for (const char* k : known)
          list += (list.empty() ? "" : ", ") + std::string(k);
        fail(uri.text,
             "unknown parameter '" + key + "' for " + uri.scheme + ":// (known: " + list + ")");
      }
    }
  }

  const std::string* find(const std::string& key) const {
    for (const auto& [k, v] : uri_.params)
      if (k == key) return &v;
    return nullptr;
  }

  int integer(const std::string& key, int fallback, int lo, int hi) const {
    const std::string* v = find(key);
    if (!v) return fallback;
    int value = 0;
    const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), value);
    if (ec != std::errc() || end != v->data() + v->size() || value < lo || value > hi) {
      fail(uri_.text, key + " must be an integer in [" + std::to_string(lo) + ", " +
                          std::to_string(hi) + "], got '" + *v + "'");
    }
    return value;
  }

  double number(const std::string& key, double fallback, double lo, double hi) const {
    const std::string* v = find(key);
    if (!v) return fallback;
    double value = 0.0;
    const auto [end, ec] = std::from_chars(v->data(), v->data() + v->size(), value);
    if (ec != std::errc() || end != v->data() + v->size() || !std::isfinite(value) || value < lo ||
        value > hi) {
      fail(uri_.text,
           key + " must be a number in [" + trim(lo) + ", " + trim(hi) + "], got '" + *v + "'");
    }
    return value;
  }

  // One of the given words; returns its index.
  std::size_t choice(const std::string& key, std::size_t fallback,
                     std::initializer_list<const char*> words) const {
    const std::string* v = find(key);
    if (!v) return fallback;
    std::size_t i = 0;
    std::string list;
    for (const char* w : words) {
      if (*v == w) return i;
      list += (i == 0 ? "" : (i + 1 == words.size() ? " or " : ", ")) + std::string(w);
      ++i;
    }
    fail(uri_.text, key + " must be " + list + ", got '" + *v + "'");
  }

  PixelFormat output(PixelFormat fallback) const {
    const std::size_t i = choice("output", fallback == PixelFormat::Bgr8 ? 0 : 1, {"bgr", "gray"});
    return i == 0 ? PixelFormat::Bgr8 : PixelFormat::Gray8;
  }

 private:
  static std::string trim(double v) {
    std::string s = std::to_string(v);
    s.erase(s.find_last_not_of('0') + 1);
    if (!s.empty() && s.back() == '.') s.pop_back();
    return s;
  }

  const FrameSourceUri& uri_;
};

void expect_scheme(const FrameSourceUri& uri, const char* scheme) {
  if (uri.scheme != scheme)
    fail(uri.text,
         std::string("expected a ") + scheme + ":// URI, got scheme '" + uri.scheme + "'");
}

}  // namespace

FrameSourceUri parse_frame_source_uri(const std::string& text) {
  if (text.find('\0') != std::string::npos)
    fail(text, "a NUL byte is not allowed in a frame source URI");
  const std::size_t sep = text.find("://");
  if (sep == std::string::npos || sep == 0)
    fail(text, "not a frame source URI (expected v4l2://, libcamera:// or replay://)");
  FrameSourceUri uri;
  uri.text = text;
  uri.scheme = text.substr(0, sep);
  if (uri.scheme != "v4l2" && uri.scheme != "libcamera" && uri.scheme != "replay")
    fail(text, "unknown scheme '" + uri.scheme + "' (expected v4l2, libcamera or replay)");
  const std::string_view rest = std::string_view(text).substr(sep + 3);
  const std::size_t q = rest.find('?');
  uri.path = percent_decode(text, rest.substr(0, q), "path");
  if (q == std::string_view::npos) return uri;
  std::string_view query = rest.substr(q + 1);
  while (!query.empty()) {
    const std::size_t amp = query.find('&');
    const std::string_view item = query.substr(0, amp);
    query = amp == std::string_view::npos ? std::string_view() : query.substr(amp + 1);
    if (item.empty()) continue;  // tolerate "a=1&&b=2" and a trailing '&'
    const std::size_t eq = item.find('=');
    if (eq == std::string_view::npos)
      fail(text, "parameter '" + std::string(item) + "' has no value (expected key=value)");
    std::string key = percent_decode(text, item.substr(0, eq), "parameter name");
    if (key.empty()) fail(text, "parameter with an empty name");
    std::string value = percent_decode(text, item.substr(eq + 1), key);
    for (const auto& p : uri.params)
      if (p.first == key) fail(text, "parameter '" + key + "' given twice");
    uri.params.emplace_back(std::move(key), std::move(value));
  }
  return uri;
}

std::filesystem::path default_timestamps_path(const std::filesystem::path& clip) {
  std::error_code ec;
  if (std::filesystem::is_directory(clip, ec)) return clip / "timestamps.json";
  std::filesystem::path p = clip;
  return p.replace_extension(".json");
}

V4l2SourceOptions v4l2_options(const FrameSourceUri& uri) {
  expect_scheme(uri, "v4l2");
  const Params params(uri, {"width", "height", "fps", "format", "output", "buffers", "timeout_ms"});
  V4l2SourceOptions o;
  o.uri = uri.text;
  o.device = uri.path;
  if (o.device.empty() || o.device.front() != '/')
    fail(uri.text, "device path must be absolute, e.g. v4l2:///dev/video0, got '" + o.device + "'");
  o.width = params.integer("width", 0, 1, 16384);
  o.height = params.integer("height", 0, 1, 16384);
  o.fps = params.number("fps", 0.0, 0.1, 1000.0);
  o.format = static_cast<V4l2PixelFormat>(params.choice("format", 0, {"yuyv", "mjpeg", "grey"}));
  o.output =
      params.output(o.format == V4l2PixelFormat::Grey ? PixelFormat::Gray8 : PixelFormat::Bgr8);
  o.buffers = params.integer("buffers", 4, 2, 32);
  o.timeout_ms = params.integer("timeout_ms", 2000, 1, 600000);
  return o;
}

LibcameraSourceOptions libcamera_options(const FrameSourceUri& uri) {
  expect_scheme(uri, "libcamera");
  const Params params(uri, {"width", "height", "output", "timeout_ms", "exposure_s", "gain"});
  LibcameraSourceOptions o;
  o.uri = uri.text;
  o.camera_id = uri.path == "auto" ? std::string() : uri.path;
  o.width = params.integer("width", 0, 1, 16384);
  o.height = params.integer("height", 0, 1, 16384);
  if ((o.width == 0) != (o.height == 0)) fail(uri.text, "width and height must be given together");
  o.output = params.output(PixelFormat::Bgr8);
  o.timeout_ms = params.integer("timeout_ms", 2000, 1, 600000);
  o.exposure_s = params.number("exposure_s", 0.0, 1e-6, 2000.0);
  o.analogue_gain = static_cast<float>(params.number("gain", 0.0, 0.01, 1000.0));
  if (o.analogue_gain > 0.0f && o.exposure_s == 0.0)
    fail(uri.text, "gain needs exposure_s (a manual exposure)");
  return o;
}

ReplaySourceOptions replay_options(const FrameSourceUri& uri) {
  expect_scheme(uri, "replay");
  const Params params(uri, {"timestamps", "pace", "loop", "output"});
  ReplaySourceOptions o;
  o.uri = uri.text;
  if (uri.path.empty()) fail(uri.text, "clip path is empty (expected replay://clip.mkv)");
  o.clip = uri.path;
  if (const std::string* ts = params.find("timestamps")) {
    if (ts->empty()) fail(uri.text, "timestamps must be a path, got ''");
    o.timestamps = *ts;
  } else {
    o.timestamps = default_timestamps_path(o.clip);
  }
  o.pace =
      params.choice("pace", 0, {"realtime", "asap"}) == 0 ? ReplayPace::Realtime : ReplayPace::Asap;
  o.loop = params.choice("loop", 0, {"0", "1"}) == 1;
  o.output = params.output(PixelFormat::Bgr8);
  return o;
}

}  // namespace tilf::capture
