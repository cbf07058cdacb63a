// The /v1 route handlers (docs/api.md). Each validates its input into HttpError (one error
// shape, the offending field named) before it touches the timeline, so a refused request
// changes nothing.
#include <tilf/ilf/ilf_file.hpp>
#include <tilf/ilf/layout.hpp>
#include <tilf/ilf/slice.hpp>
#include <tilf/render/frame_layers.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/json_reader.hpp>

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <thread>

#include "api_internal.hpp"
#include "idempotency.hpp"
#include "version.hpp"  // generated
#include "web_assets.hpp"

namespace tilf::server {
namespace {

using Context = ApiService::Context;
using httplib::Request;
using httplib::Response;

constexpr double kMaxSeconds = kMaxTimeSeconds;  // TemporalIlf's bound: t · 1e9 fits in int64

double seconds(std::int64_t ns) {
  return static_cast<double>(ns) * 1e-9;
}

// ---- input -------------------------------------------------------------------------------

nlohmann::json parse_body(const Request& req) {
  if (req.body.empty())
    throw HttpError(400, "malformed_json", "", "the request body is empty; expected JSON");
  try {
    return parse_json(req.body);  // bounded depth, no duplicate keys
  } catch (const JsonError& e) {
    // Not JSON at all is malformed_json; JSON we refuse (too deep, a duplicate key, 1e999) is
    // invalid, at the offending field.
    throw HttpError(400, e.malformed() ? "malformed_json" : "invalid", e.field(),
                    "the request body: " + std::string(e.what()));
  }
}

std::optional<std::string> param(const Request& req, const std::string& name) {
  if (!req.has_param(name)) return std::nullopt;
  return req.get_param_value(name);
}

double parse_number(const std::string& text, const std::string& field) {
  double v = 0.0;
  const char* end = text.data() + text.size();
  const auto [ptr, ec] = std::from_chars(text.data(), end, v);
  // from_chars takes "nan" and "inf": a finite number is what every parameter means.
  if (text.empty() || ec != std::errc() || ptr != end || !std::isfinite(v))
    throw HttpError(400, "invalid", field, field + ": '" + text + "' is not a finite number");
  return v;
}

std::optional<double> number_param(const Request& req, const std::string& name) {
  const auto text = param(req, name);
  if (!text) return std::nullopt;
  return parse_number(*text, name);
}

std::int64_t integer_param(const Request& req, const std::string& name, std::int64_t fallback,
                           std::int64_t lo, std::int64_t hi) {
  const auto text = param(req, name);
  if (!text) return fallback;
  std::int64_t v = 0;
  const char* end = text->data() + text->size();
  const auto [ptr, ec] = std::from_chars(text->data(), end, v);
  if (text->empty() || ec != std::errc() || ptr != end || v < lo || v > hi) {
    throw HttpError(400, "invalid", name,
                    name + ": '" + *text + "' is not an integer in [" + std::to_string(lo) + ", " +
                        std::to_string(hi) + "]");
  }
  return v;
}

// A time parameter in seconds since the Unix epoch, as ns.
std::optional<std::int64_t> time_param(const Request& req, const std::string& name) {
  const auto s = number_param(req, name);
  if (!s) return std::nullopt;
  if (std::abs(*s) > kMaxSeconds)
    throw HttpError(400, "invalid", name, name + ": out of range (|t| <= 9.2e9 s)");
  return static_cast<std::int64_t>(std::llround(*s * 1e9));
}

// The snapshot a read at ?t= sees: the latest event at or before t; without t the DCP
// worker's newest.
SnapshotAt snapshot_param(const Request& req, Context& ctx) {
  const auto t = time_param(req, "t");
  return t ? ctx.temporal.at(*t) : ctx.temporal.latest();
}

// A slot of the render pool for an expensive read (a frame, a slice, a snapshot at a new t):
// 503 with Retry-After when the pool and its queue are full.
RenderPool::Slot render_slot(Response& res, Context& ctx) {
  try {
    return ctx.frames->pool().acquire();
  } catch (const FrameUnavailable& e) {
    res.set_header("Retry-After", "1");
    throw HttpError(503, "unavailable", "", e.what());
  }
}

enum class ImageFormat { Png, Exr };

ImageFormat format_param(const Request& req) {
  const std::string format = param(req, "format").value_or("png");
  if (format == "png") return ImageFormat::Png;
  if (format == "exr") return ImageFormat::Exr;
  throw HttpError(400, "invalid", "format", "format: 'png' or 'exr'");
}

// PNG exposure in stops.
float exposure_param(const Request& req) {
  const double e = number_param(req, "exposure").value_or(0.0);
  if (std::abs(e) > 64.0)
    throw HttpError(400, "invalid", "exposure", "exposure: out of range (|exposure| <= 64 stops)");
  return static_cast<float>(e);
}

// "a,b,c" → count finite numbers, each within ±limit.
std::vector<double> number_list(const std::string& text, std::size_t count,
                                const std::string& field, double limit) {
  std::vector<double> out;
  std::stringstream ss(text);
  std::string part;
  while (std::getline(ss, part, ',')) {
    out.push_back(parse_number(part, field));
    if (std::abs(out.back()) > limit) {
      std::ostringstream message;
      message << field << ": '" << part << "' is out of range (|value| <= " << limit << ")";
      throw HttpError(400, "invalid", field, message.str());
    }
  }
  if (out.size() != count || (!text.empty() && text.back() == ',')) {
    throw HttpError(400, "invalid", field,
                    field + ": expected " + std::to_string(count) + " numbers separated by ','");
  }
  return out;
}

// ---- output ------------------------------------------------------------------------------

nlohmann::json event_json(const TimelineEvent& e) {
  return {{"id", e.id},
          {"version", e.id},  // the snapshot version that includes it
                              // (TemporalIlf)
          {"t", seconds(e.t_ns)},
          {"t_ns", e.t_ns},
          {"received", seconds(e.received_ns)},
          {"source", e.source},
          {"state", e.state}};
}

nlohmann::json vec_json(const Vec3& v) {
  return {v.x, v.y, v.z};
}

// ---- health, metrics, scene, lights ----------------------------------------------------

void get_health(const Request&, Response& res, Context& ctx) {
  const TemporalStats s = ctx.temporal.stats();
  // Failing: the last commit failed and the database cannot be written yet; changes get 503.
  const bool failing = ctx.temporal.timeline_failing();
  nlohmann::json body = {
      {"status", ctx.stopping ? "stopping"
                 : failing    ? "degraded"
                              : "ok"},
      {"version", kTilfVersion},
      {"uptime_s",
       std::chrono::duration<double>(std::chrono::steady_clock::now() - ctx.started).count()},
      {"timeline", failing ? "failing" : "ok"},
      {"events", s.events},
      {"applied_version", s.applied_version}};
  if (failing) {
    res.set_header("Retry-After", "1");
    send_json(res, body, 503);
    return;
  }
  send_json(res, body);
}

// Readiness (a load balancer's): serving is worth it once the worker has applied the timeline
// as it stood at start (a replica started late has replayed it) and while the timeline can be
// written; 503 with the reason otherwise.
void get_ready(const Request&, Response& res, Context& ctx) {
  const char* reason = ctx.stopping                      ? "stopping"
                       : ctx.temporal.timeline_failing() ? "timeline unavailable"
                       : !ctx.temporal.ready()           ? "replaying the timeline"
                                                         : nullptr;
  const TemporalStats s = ctx.temporal.stats();
  nlohmann::json body = {
      {"ready", reason == nullptr}, {"events", s.events}, {"applied_version", s.applied_version}};
  if (reason == nullptr) return send_json(res, body);
  body["reason"] = reason;
  res.set_header("Retry-After", "1");
  send_json(res, body, 503);
}

// Liveness (a restart when it fails): the process answers. A database away is not a reason to
// restart it, so this stays 200 while /v1/health and /v1/health/ready say 503.
void get_live(const Request&, Response& res, Context&) {
  send_json(res, {{"live", true}});
}

void get_metrics(const Request&, Response& res, Context& ctx) {
  const TemporalStats s = ctx.temporal.stats();
  PrometheusText out;
  ctx.metrics.write(out);
  out.single("tilf_timeline_events", "gauge", "Events on the timeline.", s.events);
  const Timeline::CommitStats commits = ctx.temporal.timeline().commit_stats();
  out.single("tilf_timeline_commits_total", "counter",
             "SQLite transactions (one sync each) that stored the events; concurrent changes "
             "share one.",
             commits.commits);
  out.single("tilf_snapshot_version", "gauge", "The DCP worker's latest snapshot version.",
             s.applied_version);
  out.single("tilf_dcp_runs_total", "counter", "DCP runs of the worker.", s.dcp_runs);
  out.single("tilf_dcp_coalesced_changes_total", "counter",
             "Changes folded into another change's DCP run.", s.coalesced);
  out.single("tilf_dcp_rays_total", "counter", "Rays cast by DCP runs.", s.rays);
  out.single("tilf_snapshots_recomputed_total", "counter", "Snapshots computed on demand.",
             s.recomputed);
  out.single("tilf_dcp_last_run_seconds", "gauge", "Duration of the last DCP run.",
             s.last_dcp_seconds);
  out.single("tilf_snapshot_cache_bytes", "gauge",
             "Memory the cached snapshots hold (their model fields; --snapshot-cache).",
             s.snapshot_cache_bytes);
  std::size_t running = 0, ended = 0;
  for (const SessionInfo& i : ctx.sessions->local())  // a replica's own: they sum over replicas
    (i.state == SessionState::Running ? running : ended) += 1;
  out.family("tilf_sessions", "gauge", "Tracking sessions this replica runs or ran, by state.");
  out.sample("tilf_sessions", {{"state", "running"}}, running);
  out.sample("tilf_sessions", {{"state", "ended"}}, ended);
  out.single("tilf_session_changes_total", "counter", "Changes sessions put on the timeline.",
             ctx.session_changes.load());
  out.single("tilf_sse_clients", "gauge",
             "Open streams: the timeline's events and progressive frames.", ctx.streams.load());
  if (ctx.http != nullptr) {
    const TransportStats t = ctx.http->stats();
    out.single("tilf_http_connections_total", "counter", "Connections accepted.", t.connections);
    out.single("tilf_http_connections_open", "gauge", "Connections open now.", t.open);
    out.family("tilf_http_refused_total", "counter",
               "Requests and connections refused before routing, by error code.");
    for (const auto& [code, n] : t.refused)
      out.sample("tilf_http_refused_total", {{"code", code}}, n);
  }
  ctx.frames->stats().write(out);
  res.status = 200;
  res.set_content(out.str(), "text/plain; version=0.0.4");
}

// What frames render: the cameras, each as a view the viewer can orbit (its eye, a point it
// looks at level with the orbit centre, its field of view), the objects and the limits.
nlohmann::json frames_json(const FrameRenderer& frames, const Scene& room) {
  Bounds3 around = frames.objects().scene.bounds();
  if (around.empty()) around = room.capture_region;
  const Vec3 centre = 0.5f * (around.lo + around.hi);
  nlohmann::json names = nlohmann::json::array(), views = nlohmann::json::object(),
                 objects = nlohmann::json::array();
  for (const auto& [name, camera] : frames.cameras()) {
    names.push_back(name);
    const Vec3 forward = -camera.orientation[2];
    const float depth = std::max(0.1f, glm::dot(centre - camera.position, forward));
    views[name] = {{"eye", vec_json(camera.position)},
                   {"target", vec_json(camera.position + depth * forward)},
                   {"fov", glm::degrees(camera.fov_y)},
                   {"type", camera.type == CameraType::Perspective ? "perspective" : "equirect"}};
  }
  for (const Surface& o : frames.objects().scene.surfaces)
    objects.push_back(o.name);
  return {{"cameras", names},
          {"views", views},
          {"orbit_centre", vec_json(centre)},
          {"default_camera", frames.default_camera()},
          {"objects", objects},
          {"max_pixels", frames.options().max_pixels},
          {"max_spp", frames.options().max_spp}};
}

void get_scene(const Request&, Response& res, Context& ctx) {
  const Scene& room = ctx.temporal.room();
  const ilf::Ilf& ilf = ctx.temporal.ilf();
  nlohmann::json cameras = nlohmann::json::array();
  for (const auto& [name, camera] : room.cameras)
    cameras.push_back(name);
  nlohmann::json lights = nlohmann::json::array();
  for (const Light& l : ilf.lights)
    lights.push_back(ilf::light_to_json(l));
  const ilf::DcpPrecomputeReport& pre = ctx.temporal.precompute_report();
  nlohmann::json emission_scale = nlohmann::json::object();  // DCP's calibration of the models
  for (std::size_t l = 0; l < ilf.lights.size() && l < pre.emission_scale.size(); ++l)
    emission_scale[ilf.lights[l].id] = pre.emission_scale[l];
  nlohmann::json body = {
      {"name", room.name},
      {"scene_hash", room.source_hash},
      {"capture_region",
       {{"min", vec_json(room.capture_region.lo)}, {"max", vec_json(room.capture_region.hi)}}},
      {"cameras", cameras},
      {"surfaces", room.surfaces.size()},
      {"ilf",
       {{"representation", ilf.atlas != nullptr ? "atlas" : "table"},
        {"face_res", ilf.layout.face_res},
        {"dir_res", ilf.layout.dir_res},
        {"entries", ilf.atlas != nullptr ? 0 : ilf.layout.entry_count},
        {"texels", ilf.atlas != nullptr ? ilf.atlas->texel_count() : 0},
        {"scene_hash", ilf.scene_hash},
        {"region",
         {{"min", vec_json(ilf.layout.region.lo)}, {"max", vec_json(ilf.layout.region.hi)}}},
        {"light_models", lights}}},
      {"dcp",
       {{"upoints", pre.upoints},
        {"observed", pre.observed},
        {"emission_scale", emission_scale},
        {"precompute_s", pre.seconds}}},
      {"captured", to_json(ctx.temporal.lights_at_capture())}};
  body["room_bounds"] = {{"min", vec_json(room.bounds().lo)}, {"max", vec_json(room.bounds().hi)}};
  body["frames"] = frames_json(*ctx.frames, room);
  if (!ctx.options.scene_document.is_null()) body["document"] = ctx.options.scene_document;
  send_json(res, body);
}

void get_lights(const Request&, Response& res, Context& ctx) {
  // The id first: the lights read after it are at least that new. (From memory: the
  // timeline's own count would wait behind an append's fsync.)
  const std::int64_t last = ctx.temporal.stats().events;
  nlohmann::json body = to_json(ctx.temporal.lights());
  body["event_id"] = last;
  send_json(res, body);
}

const nlohmann::json* find_light(const nlohmann::json& state, const std::string& id) {
  for (const nlohmann::json& l : state.at("lights")) {
    if (l.value("id", "") == id) return &l;
  }
  return nullptr;
}

void get_light(const Request& req, Response& res, Context& ctx) {
  const std::string id = req.matches[1];
  const std::int64_t last = ctx.temporal.stats().events;
  const nlohmann::json now = to_json(ctx.temporal.lights());
  const nlohmann::json captured = to_json(ctx.temporal.lights_at_capture());
  const nlohmann::json* light = find_light(now, id);
  if (light == nullptr) throw HttpError(404, "unknown_light", "id", "no light '" + id + "'");
  const nlohmann::json* at_capture = find_light(captured, id);
  const std::optional<Light> model = ctx.temporal.light(id);
  send_json(res, {{"light", *light},
                  {"captured", at_capture ? *at_capture : nlohmann::json(nullptr)},
                  {"model", model ? light_to_json(*model) : nlohmann::json(nullptr)},
                  {"event_id", last}});
}

// ---- changes and the timeline ------------------------------------------------------------

void post_change(const Request& req, Response& res, Context& ctx) {
  const nlohmann::json body = parse_body(req);  // not an object: parse_change says so
  // A change that names no light is malformed (a change to the lights' own values is not).
  if (const auto it = body.find("lights"); it != body.end() && it->is_array() && it->empty())
    throw HttpError(400, "invalid", "lights", "lights: a change needs at least one light");
  Accepted a;
  try {
    a = ctx.temporal.post(parse_change(body), "http");  // JSON to a typed change, once
  } catch (const ChangeError& e) {
    throw HttpError(e.code() == ChangeErrorCode::Conflict ? 409 : 400,
                    ilf::change_error_code_name(e.code()), e.field(), e.what());
  } catch (const TimelineError&) {
    // Not stored, nothing changed; the timeline reopens and retries on the next change.
    res.set_header("Retry-After", "1");
    throw HttpError(503, "unavailable", "",
                    "the timeline could not store the change (nothing changed); retry later");
  }
  nlohmann::json answer = {
      {"event_id", a.event_id}, {"version", a.version}, {"t", seconds(a.t_ns)}};
  if (a.unchanged) {  // the lights were so already: no event, the current version
    answer["unchanged"] = true;
    send_json(res, answer);
    return;
  }
  res.set_header("Location", "/v1/timeline?after=" + std::to_string(a.event_id - 1) + "&limit=1");
  send_json(res, answer, 202);
}

// A POST with an optional Idempotency-Key: a retry of an answered request gets the first
// answer again (marked Idempotent-Replayed), not a second event. Keys are shared by the POST
// routes; a key reused on another route is another body.
void with_idempotency(const Request& req, Response& res, Context& ctx, const RouteHandler& post) {
  if (!req.has_header("Idempotency-Key")) return post(req, res, ctx);
  const std::string key = req.get_header_value("Idempotency-Key");
  if (req.get_header_value_count("Idempotency-Key") > 1 || !IdempotencyCache::valid_key(key)) {
    throw HttpError(400, "invalid", "Idempotency-Key",
                    "Idempotency-Key: one key of 1 to 128 printable characters");
  }
  StoredAnswer first;
  switch (ctx.idempotency.claim(key, req.path + "\n" + req.body, first)) {
    case IdempotencyCache::Claim::Replay:
      res.set_header("Idempotent-Replayed", "true");
      if (!first.location.empty()) res.set_header("Location", first.location);
      res.status = first.status;
      res.set_content(first.body, "application/json");
      return;
    case IdempotencyCache::Claim::Mismatch:
      throw HttpError(422, "idempotency_key_reused", "Idempotency-Key",
                      "Idempotency-Key: already used for another change");
    case IdempotencyCache::Claim::First:
      break;
  }
  try {
    post(req, res, ctx);
  } catch (...) {
    ctx.idempotency.abandon(key);  // refused or failed: a retry is judged anew
    throw;
  }
  ctx.idempotency.finish(key, {res.status, res.body, res.get_header_value("Location")});
}

void post_changes(const Request& req, Response& res, Context& ctx) {
  with_idempotency(req, res, ctx, post_change);
}

// ---- lights added and removed ------------------------------------------------------------

// A refused addition or removal names the light's own field ("position"), not the change's
// ("lights[0].position"): the request is one light.
HttpError light_error(const ChangeError& e, int status) {
  std::string field = e.field();
  if (field.starts_with("lights[0].")) field.erase(0, std::string_view("lights[0].").size());
  return HttpError(status, ilf::change_error_code_name(e.code()), field, e.what());
}

// Posts an addition or a removal; the 503 of a failed commit as for changes.
Accepted post_light_event(const Change& change, Response& res, Context& ctx, int unknown_status) {
  try {
    return ctx.temporal.post(change, "http");
  } catch (const ChangeError& e) {
    const bool unknown = e.code() == ChangeErrorCode::UnknownLight;
    throw light_error(e, e.code() == ChangeErrorCode::Conflict ? 409
                         : e.code() == ChangeErrorCode::Limit  ? 429
                         : unknown                             ? unknown_status
                                                               : 400);
  } catch (const TimelineError&) {
    res.set_header("Retry-After", "1");
    throw HttpError(503, "unavailable", "",
                    "the timeline could not store the change (nothing changed); retry later");
  }
}

nlohmann::json accepted_json(const Accepted& a) {
  return {{"event_id", a.event_id}, {"version", a.version}, {"t", seconds(a.t_ns)}};
}

void post_light(const Request& req, Response& res, Context& ctx) {
  Change change;
  try {
    change = parse_light_addition(parse_body(req));
  } catch (const ChangeError& e) {
    throw light_error(e, 400);
  }
  const std::string id = change.lights.lights.at(0).id;
  nlohmann::json answer = accepted_json(post_light_event(change, res, ctx, 400));
  answer["id"] = id;
  res.set_header("Location", "/v1/lights/" + id);
  send_json(res, answer, 201);
}

void post_lights(const Request& req, Response& res, Context& ctx) {
  with_idempotency(req, res, ctx, post_light);
}

void delete_light(const Request& req, Response& res, Context& ctx) {
  const std::string id = req.matches[1];
  const Accepted a = post_light_event(light_removal(id, time_param(req, "t")), res, ctx, 404);
  send_json(res, accepted_json(a), 202);
}

void get_timeline(const Request& req, Response& res, Context& ctx) {
  const auto limit = static_cast<std::size_t>(integer_param(
      req, "limit", 1000, 1, static_cast<std::int64_t>(ctx.options.max_timeline_page)));
  const auto from = time_param(req, "from");
  const auto to = time_param(req, "to");
  const bool by_id = req.has_param("after");
  if (by_id && (from || to))
    throw HttpError(400, "invalid", "after", "after: give either after or from/to, not both");
  if (from && to && *from > *to) throw HttpError(400, "invalid", "from", "from: later than to");
  // Read before the events so that every event listed with id <= it says applied correctly.
  const TemporalStats stats = ctx.temporal.stats();
  std::vector<TimelineEvent> events;
  if (by_id) {
    const std::int64_t after =
        integer_param(req, "after", 0, 0, std::numeric_limits<std::int64_t>::max());
    events = ctx.temporal.timeline().after(after, limit + 1);
  } else {
    events = ctx.temporal.timeline().range(from.value_or(std::numeric_limits<std::int64_t>::min()),
                                           to.value_or(std::numeric_limits<std::int64_t>::max()),
                                           limit + 1);
  }
  const bool truncated = events.size() > limit;
  if (truncated) events.resize(limit);
  nlohmann::json list = nlohmann::json::array();
  for (const TimelineEvent& e : events) {
    nlohmann::json j = event_json(e);
    j["applied"] = e.id <= stats.applied_version;
    list.push_back(std::move(j));
  }
  send_json(res, {{"events", std::move(list)},
                  {"truncated", truncated},
                  {"last_id", ctx.temporal.timeline().last_id()},
                  {"applied_version", stats.applied_version}});
}

std::string sse_block(const TimelineEvent& e) {
  return "id: " + std::to_string(e.id) + "\nevent: change\ndata: " + event_json(e).dump() + "\n\n";
}

}  // namespace

std::vector<RecentEvents::Block> RecentEvents::after(const Timeline& timeline,
                                                     std::int64_t after_id, std::size_t limit,
                                                     std::int64_t last_hint) {
  const auto render = [](const std::vector<TimelineEvent>& events) {
    std::vector<Block> out;
    out.reserve(events.size());
    for (const TimelineEvent& e : events)
      out.push_back({e.id, sse_block(e)});
    return out;
  };
  std::unique_lock lock(mutex_);
  if (blocks_.empty() || last_hint > blocks_.back().id) {
    const std::int64_t from = blocks_.empty() ? after_id : blocks_.back().id;
    for (Block& b : render(timeline.after(from, std::max<std::size_t>(limit, 1024))))
      blocks_.push_back(std::move(b));
    while (blocks_.size() > capacity_)
      blocks_.pop_front();
  }
  if (blocks_.empty() || after_id + 1 < blocks_.front().id) {
    lock.unlock();  // a resume from further back than the cache: straight from SQLite
    return render(timeline.after(after_id, limit));
  }
  std::vector<Block> out;
  const auto first =
      static_cast<std::size_t>(std::max<std::int64_t>(0, after_id + 1 - blocks_.front().id));
  for (std::size_t i = first; i < blocks_.size() && out.size() < limit; ++i)
    out.push_back(blocks_[i]);
  return out;
}

namespace {

// One SSE client. Events are sent from the timeline itself (so a resumed stream misses
// nothing even across restarts), then a snapshot notice when the worker's version moved.
struct Stream {
  std::int64_t sent_id = 0;
  std::int64_t notified_version = -1;
  bool opened = false;
  std::chrono::steady_clock::time_point last_write = std::chrono::steady_clock::now();
};

bool stream_step(Context& ctx, Stream& st, httplib::DataSink& sink) {
  using namespace std::chrono_literals;
  if (ctx.stopping) {
    sink.done();
    return true;
  }
  std::string out;
  if (!st.opened) {
    out += "retry: 1000\n: tilf timeline stream\n\n";  // sends the headers at once
    st.opened = true;
  }
  const TemporalStats stats = ctx.temporal.stats();  // in memory: no SQLite, no fsync wait
  if (stats.events > st.sent_id) {
    for (const RecentEvents::Block& b :
         ctx.recent.after(ctx.temporal.timeline(), st.sent_id, 256, stats.events)) {
      out += b.text;
      st.sent_id = b.id;
    }
  }
  if (stats.applied_version > st.notified_version) {
    const SnapshotAt latest = ctx.temporal.latest();
    // No id line: a notice does not move the client's Last-Event-ID.
    out += "event: snapshot\ndata: " +
           nlohmann::json{{"version", latest.version}, {"t", seconds(latest.t_ns)}}.dump() + "\n\n";
    st.notified_version = latest.version;
  }
  const auto now = std::chrono::steady_clock::now();
  if (out.empty() && now - st.last_write >= ctx.options.heartbeat) out = ": keep-alive\n\n";
  if (out.empty()) {
    // Short waits, so that stop() and gone clients are noticed quickly.
    if (st.notified_version < st.sent_id) {
      ctx.temporal.wait_applied(st.notified_version + 1, 200ms);
    } else {
      ctx.temporal.wait_event(st.sent_id, 200ms);
    }
    return sink.is_writable();
  }
  if (!sink.write(out.data(), out.size())) return false;  // the client has gone
  st.last_write = now;
  return true;
}

void get_stream(const Request& req, Response& res, Context& ctx) {
  std::int64_t start = ctx.temporal.timeline().last_id();  // default: only what comes next
  if (req.has_header("Last-Event-ID")) {
    const std::string text = req.get_header_value("Last-Event-ID");
    std::int64_t id = 0;
    const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), id);
    if (text.empty() || ec != std::errc() || ptr != text.data() + text.size() || id < 0)
      throw HttpError(400, "invalid", "Last-Event-ID", "Last-Event-ID: not an event id");
    start = id;
  } else if (req.has_param("after")) {
    start = integer_param(req, "after", 0, 0, std::numeric_limits<std::int64_t>::max());
  }
  if (ctx.stopping) throw HttpError(503, "unavailable", "", "the service is stopping");
  // Each stream holds a pool thread for its life: past the limit, refuse rather than starve
  // the other routes.
  if (++ctx.streams > ctx.options.max_streams) {
    --ctx.streams;
    throw HttpError(503, "unavailable", "",
                    "too many open streams (" + std::to_string(ctx.options.max_streams) + ")");
  }
  auto st = std::make_shared<Stream>();
  st->sent_id = start;
  res.status = 200;
  res.set_header("Cache-Control", "no-cache");
  res.set_chunked_content_provider(
      "text/event-stream",
      [&ctx, st](std::size_t, httplib::DataSink& sink) { return stream_step(ctx, *st, sink); },
      [&ctx](bool) { --ctx.streams; });
}

// ---- ILF slices --------------------------------------------------------------------------

// An image of the snapshot: X-Tilf-Version and X-Tilf-Time name it.
// An image of the snapshot: its version and time in the headers.
void send_bytes(Response& res, const SnapshotAt& snap, const std::vector<unsigned char>& bytes,
                const char* type) {
  res.set_header("X-Tilf-Version", std::to_string(snap.version));
  res.set_header("X-Tilf-Time", std::to_string(seconds(snap.t_ns)));
  res.status = 200;
  res.set_content(reinterpret_cast<const char*>(bytes.data()), bytes.size(), type);
}

void send_image(Response& res, const SnapshotAt& snap, const Image& img, ImageFormat format,
                float exposure) {
  if (format == ImageFormat::Png) {
    send_bytes(res, snap, encode_png(img, exposure), "image/png");
  } else {
    send_bytes(res, snap, encode_exr(img), "image/x-exr");
  }
}

void get_slice(const Request& req, Response& res, Context& ctx) {
  const ImageFormat format = format_param(req);
  const float exposure = exposure_param(req);
  const auto at_text = param(req, "at");
  auto face_text = param(req, "face");
  if (at_text && face_text)
    throw HttpError(400, "invalid", "face", "face: give either at or face, not both");
  if (!at_text && !face_text)
    throw HttpError(400, "invalid", "at", "at: give at=x,y,z or face=NAME&dir=theta,phi");
  const ilf::Layout& layout = ctx.temporal.ilf().layout;

  // Validate everything before the (possibly expensive) snapshot.
  Vec3 at(0.0f);
  int width = 128, height = 64;
  int face = 0;
  float theta = 0.0f, phi = 0.0f;
  if (at_text) {
    // A point of the room, in metres: the bound keeps the float conversion finite.
    const std::vector<double> p = number_list(*at_text, 3, "at", 1e6);
    at = Vec3(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
    if (!layout.region.contains(at))
      throw HttpError(400, "invalid", "at", "at: the point lies outside the capture region");
    if (const auto r = param(req, "res")) {
      const auto x = r->find('x');
      const std::int64_t max = static_cast<std::int64_t>(ctx.options.max_slice_pixels);
      std::int64_t w = 0, h = 0;
      const auto parse = [&](std::string_view s, std::int64_t& v) {
        const auto [ptr, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
        return !s.empty() && ec == std::errc() && ptr == s.data() + s.size() && v > 0 && v <= max;
      };
      if (x == std::string::npos || !parse(std::string_view(*r).substr(0, x), w) ||
          !parse(std::string_view(*r).substr(x + 1), h)) {
        throw HttpError(400, "invalid", "res", "res: expected WxH, two positive integers");
      }
      if (w * h > max) {
        throw HttpError(400, "too_large", "res",
                        "res: at most " + std::to_string(max) + " pixels per slice");
      }
      width = static_cast<int>(w), height = static_cast<int>(h);
    }
  } else {
    // A '+' in a query string decodes to a space: "+y" arrives as " y".
    if (!face_text->empty() && face_text->front() == ' ') face_text->front() = '+';
    const auto f = ilf::face_from_name(*face_text);
    if (!f) throw HttpError(400, "invalid", "face", "face: one of -x +x -y +y -z +z");
    face = *f;
    // Degrees: phi beyond a turn means nothing more, and 1e300 would be infinite as a float.
    const std::vector<double> d = number_list(param(req, "dir").value_or("0,0"), 2, "dir", 360.0);
    if (d[0] < 0.0 || d[0] > 90.0)
      throw HttpError(400, "invalid", "dir", "dir: theta must be in [0, 90] degrees");
    theta = glm::radians(static_cast<float>(d[0]));
    phi = glm::radians(static_cast<float>(d[1]));
  }
  const RenderPool::Slot slot = render_slot(res, ctx);  // the snapshot and its table cost
  const SnapshotAt snap = snapshot_param(req, ctx);
  const std::shared_ptr<const ilf::Ilf> table = ctx.frames->table(snap);
  const Image img = at_text ? ilf::slice_at(*table, at, width, height, true)
                            : ilf::face_slice(*table, face, theta, phi);
  send_image(res, snap, img, format, exposure);
}

// ---- frames ------------------------------------------------------------------------------

// ?eye=x,y,z&target=x,y,z[&fov=degrees]: the named camera moved (both points, in metres).
std::optional<CameraPose> pose_param(const Request& req) {
  const auto eye = param(req, "eye"), target = param(req, "target");
  if (!eye && !target) {
    if (req.has_param("fov"))
      throw HttpError(400, "invalid", "fov", "fov: only with eye and target");
    return std::nullopt;
  }
  if (!eye || !target) {
    throw HttpError(400, "invalid", eye ? "target" : "eye",
                    "eye and target: a moved camera needs both");
  }
  const auto point = [](const std::string& text, const std::string& field) {
    const std::vector<double> p = number_list(text, 3, field, 1e6);
    return Vec3(static_cast<float>(p[0]), static_cast<float>(p[1]), static_cast<float>(p[2]));
  };
  CameraPose pose{point(*eye, "eye"), point(*target, "target"), std::nullopt};
  if (glm::length(pose.target - pose.eye) < 1e-3f)
    throw HttpError(400, "invalid", "target", "target: must be at least 1 mm from eye");
  if (const auto fov = number_param(req, "fov")) {
    if (!(*fov >= 1.0 && *fov <= 170.0))
      throw HttpError(400, "invalid", "fov", "fov: the vertical field of view, 1 to 170 degrees");
    pose.fov_y = glm::radians(static_cast<float>(*fov));
  }
  return pose;
}

// The camera, size and samples of a frame request, within the service's limits.
FrameRequest frame_request(const Request& req, const FrameRenderer& frames) {
  const FrameOptions& limits = frames.options();
  FrameRequest f;
  f.camera = param(req, "camera").value_or(frames.default_camera());
  if (!frames.cameras().contains(f.camera)) {
    std::string names;
    for (const auto& [name, camera] : frames.cameras())
      names += (names.empty() ? "" : ", ") + name;
    throw HttpError(400, "invalid", "camera",
                    "camera: no camera '" + f.camera + "' (cameras: " + names + ")");
  }
  const auto max_side = static_cast<std::int64_t>(limits.max_pixels);
  f.width = static_cast<int>(
      integer_param(req, "width", limits.width, 1, std::min<std::int64_t>(max_side, 1 << 16)));
  f.height = static_cast<int>(
      integer_param(req, "height", limits.height, 1, std::min<std::int64_t>(max_side, 1 << 16)));
  if (static_cast<std::size_t>(f.width) * static_cast<std::size_t>(f.height) > limits.max_pixels) {
    throw HttpError(
        400, "too_large", "width",
        "width x height: at most " + std::to_string(limits.max_pixels) + " pixels per frame");
  }
  f.spp = static_cast<int>(
      integer_param(req, "spp", std::min(limits.spp, limits.max_spp), 1, limits.max_spp));
  f.pose = pose_param(req);
  return f;
}

void get_frame(const Request& req, Response& res, Context& ctx) {
  FrameRenderer& frames = *ctx.frames;
  const ImageFormat format = format_param(req);
  const float exposure = exposure_param(req);
  const FrameRequest f = frame_request(req, frames);
  // layers=composite: the compositing layers in one multichannel EXR (docs/rendering.md).
  const std::optional<std::string> layers = param(req, "layers");
  if (layers && *layers != "composite")
    throw HttpError(400, "invalid", "layers", "layers: 'composite' (or leave it out)");
  if (layers && format != ImageFormat::Exr)
    throw HttpError(400, "invalid", "layers", "layers: the layers need format=exr");
  const RenderPool::Slot slot = render_slot(res, ctx);
  const SnapshotAt snap = snapshot_param(req, ctx);
  const auto client_gone = [&req, &ctx] {
    return ctx.http != nullptr && !ctx.http->client_connected(req);
  };
  try {
    if (layers) {
      const FrameLayers l = frames.render_layers(slot, snap, f, client_gone);
      send_bytes(res, snap, encode_exr(l.width(), l.height(), exr_channels(l)), "image/x-exr");
    } else {
      send_image(res, snap, frames.render(slot, snap, f, client_gone), format, exposure);
    }
  } catch (const FrameCancelled& e) {
    throw HttpError(503, "cancelled", "", e.what());  // nobody is left to read it
  }
  res.set_header("X-Tilf-Camera", f.camera);
}

// ---- progressive frames ------------------------------------------------------------------

constexpr const char* kFrameBoundary = "tilf-frame";

// One client of GET /v1/frames/stream: what it asked for and the frame being refined.
struct FrameStream {
  FrameRequest request;              // spp: the samples per pixel to refine to
  std::optional<std::int64_t> t_ns;  // unset: follow the DCP worker's newest snapshot
  bool jpeg = true;
  float exposure = 0.0f;
  std::optional<FrameRefinement> frame;
  double seconds_per_sample = 0.0;  // of the last pass, per sample per pixel
};

// The snapshot the stream shows now, and whether a later event could still change it.
std::pair<SnapshotAt, bool> stream_snapshot(Context& ctx, const FrameStream& st) {
  if (!st.t_ns) return {ctx.temporal.latest(), true};
  const SnapshotAt snap = ctx.temporal.at(*st.t_ns);
  return {snap, *st.t_ns >= ctx.temporal.last_event().t_ns};
}

// Samples for the next pass: doubling (1, 1, 2, 4 …, so every refinement halves the noise's
// variance) but about a quarter second at most, so a gone client or a new version is noticed
// within a pass.
int next_pass(const FrameStream& st) {
  const int done = st.frame->samples(), left = st.request.spp - done;
  int n = std::max(1, done);
  if (st.seconds_per_sample > 0.0)
    n = std::min(n, std::max(1, static_cast<int>(0.25 / st.seconds_per_sample)));
  return std::min(n, left);
}

std::string frame_part(const FrameStream& st, const SnapshotAt& snap) {
  const Image img = st.frame->image();
  const std::vector<unsigned char> bytes =
      st.jpeg ? encode_jpeg(img, st.exposure) : encode_png(img, st.exposure);
  char head[320];
  std::snprintf(head, sizeof head,
                "--%s\r\nContent-Type: %s\r\nContent-Length: %zu\r\nX-Tilf-Version: %lld\r\n"
                "X-Tilf-Time: %.9f\r\nX-Tilf-Samples: %d\r\n\r\n",
                kFrameBoundary, st.jpeg ? "image/jpeg" : "image/png", bytes.size(),
                static_cast<long long>(snap.version), seconds(snap.t_ns), st.frame->samples());
  std::string part(head);
  part.append(reinterpret_cast<const char*>(bytes.data()), bytes.size());
  part += "\r\n";
  return part;
}

// One step of the stream: a pass and its image, or a short wait once the frame is refined.
bool frame_stream_step(const Request& req, Context& ctx, FrameStream& st, httplib::DataSink& sink) {
  using namespace std::chrono_literals;
  if (ctx.stopping) {
    sink.done();
    return true;
  }
  if (ctx.http != nullptr && !ctx.http->client_connected(req)) return false;
  const auto [snap, may_change] = stream_snapshot(ctx, st);
  const bool restart = !st.frame || st.frame->version() != snap.version;
  if (!restart && st.frame->samples() >= st.request.spp) {
    if (!may_change) {
      sink.done();
      return true;
    }
    ctx.temporal.wait_applied(snap.version + 1, 200ms);  // then look again
    return true;
  }
  try {
    const RenderPool::Slot slot = ctx.frames->pool().acquire();
    if (restart) {
      st.frame.emplace(ctx.frames->refine(slot, snap, st.request));
      st.seconds_per_sample = 0.0;
    }
    const int n = next_pass(st);
    const auto t0 = std::chrono::steady_clock::now();
    st.frame->add_samples(slot, n);
    st.seconds_per_sample =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() / n;
  } catch (const FrameUnavailable&) {
    std::this_thread::sleep_for(100ms);  // every slot busy: try again, the client keeps waiting
    return true;
  }
  const std::string part = frame_part(st, snap);
  return sink.write(part.data(), part.size());  // false: the client has gone
}

void get_frame_stream(const Request& req, Response& res, Context& ctx) {
  auto st = std::make_shared<FrameStream>();
  st->request = frame_request(req, *ctx.frames);
  st->request.spp = static_cast<int>(
      integer_param(req, "spp", ctx.frames->options().max_spp, 1, ctx.frames->options().max_spp));
  const std::string format = param(req, "format").value_or("jpeg");
  if (format != "jpeg" && format != "png")
    throw HttpError(400, "invalid", "format", "format: 'jpeg' or 'png'");
  st->jpeg = format == "jpeg";
  st->exposure = exposure_param(req);
  st->t_ns = time_param(req, "t");
  if (ctx.stopping) throw HttpError(503, "unavailable", "", "the service is stopping");
  // A stream holds a stream thread for its life, as the timeline's do: one limit for both.
  if (++ctx.streams > ctx.options.max_streams) {
    --ctx.streams;
    throw HttpError(503, "unavailable", "",
                    "too many open streams (" + std::to_string(ctx.options.max_streams) + ")");
  }
  res.status = 200;
  res.set_header("Cache-Control", "no-cache");
  res.set_header("X-Tilf-Camera", st->request.camera);
  res.set_chunked_content_provider(
      std::string("multipart/x-mixed-replace; boundary=") + kFrameBoundary,
      [&req, &ctx, st](std::size_t, httplib::DataSink& sink) {
        return frame_stream_step(req, ctx, *st, sink);
      },
      [&ctx](bool) { --ctx.streams; });
}

// ---- sessions ----------------------------------------------------------------------------

void post_session(const Request& req, Response& res, Context& ctx) {
  const nlohmann::json body = parse_body(req);
  SessionRequest r;
  try {
    const json_reader::JsonObject b(body, "");
    b.allow({"source", "config", "max_frames", "exposure"}, "a session");
    r.source = b.string("source");
    r.config = b.object("config").value();
    r.max_frames = b.integer_or("max_frames", r.max_frames, json_reader::kNonNegative);
    // The frames' relative exposure (docs/tracking.md): the tracker divides pixel values by
    // it, so its range bounds the intensities a session can post, at both ends.
    if (b.has("exposure")) r.exposure = b.number_double("exposure", {1e-6, false, 1e6, false});
  } catch (const FieldError& e) {
    throw HttpError(400, "invalid", e.field(), e.what());
  }
  std::string id;
  try {
    id = ctx.sessions->start(r);
  } catch (const SessionError& e) {
    throw HttpError(e.code() == "limit" ? 429 : 400, e.code(), e.field(), e.what());
  }
  res.set_header("Location", "/v1/sessions/" + id);
  send_json(res, ctx.sessions->get(id)->to_json(), 201);
}

void get_sessions(const Request&, Response& res, Context& ctx) {
  nlohmann::json list = nlohmann::json::array();
  for (const SessionInfo& i : ctx.sessions->list())
    list.push_back(i.to_json());
  send_json(res,
            {{"sessions", std::move(list)}, {"max_running", ctx.sessions->options().max_running}});
}

void get_session(const Request& req, Response& res, Context& ctx) {
  const std::string id = req.matches[1];
  const auto info = ctx.sessions->get(id);
  if (!info) throw HttpError(404, "not_found", "id", "no session '" + id + "'");
  send_json(res, info->to_json());
}

void delete_session(const Request& req, Response& res, Context& ctx) {
  const std::string id = req.matches[1];
  const auto info = ctx.sessions->stop(id);
  if (!info) throw HttpError(404, "not_found", "id", "no session '" + id + "'");
  send_json(res, info->to_json());
}

void get_openapi(const Request&, Response& res, Context&) {
  send_json(res, openapi_document());
}

// ---- the viewer --------------------------------------------------------------------------

RouteHandler web_asset(const WebAsset& asset) {
  return [&asset](const Request&, Response& res, Context&) {
    // The page talks to this service only, and runs only its own script.
    res.set_header("Content-Security-Policy",
                   "default-src 'self'; img-src 'self' blob: data:; connect-src 'self'; "
                   "frame-ancestors 'none'");
    res.set_header("X-Content-Type-Options", "nosniff");
    res.set_header("Cache-Control", "no-cache");
    res.status = 200;
    res.set_content(asset.body.data(), asset.body.size(), std::string(asset.content_type));
  };
}

}  // namespace

std::vector<Route> api_routes() {
  using enum Access;
  std::vector<Route> routes = {
      {"GET", "/v1/health", Open, false, get_health},
      {"GET", "/v1/health/ready", Open, false, get_ready},
      {"GET", "/v1/health/live", Open, false, get_live},
      {"GET", "/v1/metrics", Open, false, get_metrics},
      {"GET", "/v1/openapi.json", Open, false, get_openapi},
      {"GET", "/v1/scene", Open, false, get_scene},
      {"GET", "/v1/lights", Open, false, get_lights},
      {"GET", "/v1/lights/{id}", Open, false, get_light},
      {"POST", "/v1/lights", Write, false, post_lights},
      {"DELETE", "/v1/lights/{id}", Write, false, delete_light},
      {"POST", "/v1/changes", Write, false, post_changes},
      {"GET", "/v1/timeline", Open, false, get_timeline},
      {"GET", "/v1/timeline/stream", Open, true, get_stream},
      {"GET", "/v1/frames", Read, false, get_frame},
      {"GET", "/v1/frames/stream", Read, true, get_frame_stream},
      {"GET", "/v1/ilf/slice", Read, false, get_slice},
      {"POST", "/v1/sessions", Write, false, post_session},
      {"GET", "/v1/sessions", Open, false, get_sessions},
      {"GET", "/v1/sessions/{id}", Open, false, get_session},
      {"DELETE", "/v1/sessions/{id}", Write, false, delete_session},
  };
  for (const WebAsset& asset : web_assets())
    routes.push_back({"GET", std::string(asset.path), Open, false, web_asset(asset)});
  return routes;
}

}  // namespace tilf::server
