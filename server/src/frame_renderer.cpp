#include <tilf/server/frame_renderer.hpp>

#include <spdlog/spdlog.h>
#include <tilf/ilf/object_render.hpp>
#include <tilf/render/frame_layers.hpp>
#include <tilf/render/renderer.hpp>
#include <tilf/server/heap.hpp>

#include <chrono>
#include <cmath>
#include <future>
#include <numbers>
#include <sstream>

#include "prometheus.hpp"

namespace tilf::server {

// ---- the render pool ---------------------------------------------------------------------

RenderPool::RenderPool(std::size_t slots, std::size_t queue)
    : slots_(std::max<std::size_t>(slots, 1)), queue_(queue) {}

RenderPool::Slot& RenderPool::Slot::operator=(Slot&& o) noexcept {
  if (this != &o) {
    release();
    pool_ = std::exchange(o.pool_, nullptr);
  }
  return *this;
}

void RenderPool::Slot::release() {
  if (pool_ == nullptr) return;
  {
    const std::lock_guard lock(pool_->mutex_);
    --pool_->running_;
  }
  pool_->freed_.notify_one();
  pool_ = nullptr;
}

RenderPool::Slot RenderPool::acquire() {
  std::unique_lock lock(mutex_);
  if (!stopped_ && running_ < slots_ && queued_ == 0) {
    ++running_;
    return Slot(this);
  }
  if (stopped_) throw FrameUnavailable("the service is stopping");
  if (queued_ >= queue_) {
    ++rejected_;
    throw FrameUnavailable("every render slot is busy (" + std::to_string(slots_) + " rendering, " +
                           std::to_string(queued_) + " waiting)");
  }
  ++queued_;
  freed_.wait(lock, [&] { return stopped_ || running_ < slots_; });
  --queued_;
  if (stopped_) {
    freed_.notify_all();
    throw FrameUnavailable("the service is stopping");
  }
  ++running_;
  return Slot(this);
}

void RenderPool::stop() {
  {
    const std::lock_guard lock(mutex_);
    stopped_ = true;
  }
  freed_.notify_all();
}

std::size_t RenderPool::running() const {
  const std::lock_guard lock(mutex_);
  return running_;
}
std::size_t RenderPool::queued() const {
  const std::lock_guard lock(mutex_);
  return queued_;
}
std::uint64_t RenderPool::rejected() const {
  const std::lock_guard lock(mutex_);
  return rejected_;
}

// ---- metrics -----------------------------------------------------------------------------

void FrameStats::write(PrometheusText& out) const {
  out.single("tilf_frames_rendered_total", "counter", "Frames rendered by GET /v1/frames.", frames);
  out.family("tilf_frame_render_seconds", "histogram",
             "Render time of a frame (after its snapshot is ready).");
  out.histogram("tilf_frame_render_seconds", {}, kBuckets, buckets, render_seconds, frames);
  out.single("tilf_frame_renders", "gauge", "Frames rendering now.", running);
  out.single("tilf_frame_renders_queued", "gauge", "Frames waiting for a render slot.", queued);
  out.single("tilf_frame_renders_rejected_total", "counter",
             "Frames refused for want of a slot (503).", rejected);
  out.single("tilf_frame_renders_cancelled_total", "counter",
             "Frames stopped because their client went away.", cancelled);
  out.single("tilf_frame_refinement_passes_total", "counter",
             "Passes of progressive frames (GET /v1/frames/stream).", refinement_passes);
  out.single("tilf_snapshot_materializations_total", "counter",
             "Snapshot versions materialised into a table (frames and slices).", materializations);
  out.single("tilf_snapshot_materialization_cache_hits_total", "counter",
             "Table lookups that found the version materialised or being materialised.",
             cache_hits);
  out.single("tilf_snapshot_materialization_seconds_total", "counter",
             "Time spent materialising snapshots.", materialize_seconds);
  out.single("tilf_snapshot_tables_cached", "gauge", "Materialised versions in the cache.", cached);
  out.single("tilf_snapshot_tables_cached_bytes", "gauge",
             "Memory the materialised versions in the cache hold.", cached_bytes);
  out.single("tilf_frame_scenes_bytes", "gauge",
             "Memory the ray-tracing scenes of the versions' object renderers hold.", scene_bytes);
}

// ---- the renderer ------------------------------------------------------------------------

// One snapshot version, ready to read: its table, and (built on the first frame) the object
// renderer lit by it.
struct FrameRenderer::Prepared {
  std::shared_ptr<const ilf::Ilf> table;
  std::once_flag once;
  std::unique_ptr<const ilf::IlfObjectRenderer> lit;
};

struct FrameRenderer::Entry {
  std::int64_t version = 0;
  std::uint64_t ticket = 0;  // tells a rebuilt entry of the same version from a failed one
  std::shared_future<std::shared_ptr<Prepared>> ready;
};

namespace {

ObjectSet load_checked(const FrameOptions& o, const Scene& room, const ilf::Ilf& capture) {
  if (!o.objects) return {};
  ObjectSet objects = load_objects(*o.objects);
  try {
    check_objects_inside(objects, capture.layout.region);
    catcher_surfaces(objects, room);
  } catch (const SceneError& e) {
    throw SceneError(o.objects->string(), e.field(), e.message());
  }
  return objects;
}

}  // namespace

FrameRenderer::FrameRenderer(const TemporalIlf& temporal, const FrameOptions& options)
    : temporal_(temporal),
      options_(options),
      objects_(load_checked(options, temporal.room(), temporal.ilf())),
      pool_(options.max_renders, options.render_queue),
      capture_(std::make_shared<Prepared>()) {
  if (options_.cache < 1) throw std::invalid_argument("frames: the cache needs at least 1 version");
  cameras_ = objects_.scene.cameras;
  cameras_.insert(temporal.room().cameras.begin(), temporal.room().cameras.end());
  if (cameras_.contains("main")) {
    default_camera_ = "main";
  } else if (!objects_.scene.cameras.empty()) {
    default_camera_ = objects_.scene.cameras.begin()->first;
  } else if (!temporal.room().cameras.empty()) {
    default_camera_ = temporal.room().cameras.begin()->first;
  }
  // The capture outlives the service (TemporalIlf owns it): no ownership taken.
  capture_->table =
      std::shared_ptr<const ilf::Ilf>(std::shared_ptr<const ilf::Ilf>{}, &temporal.ilf());
}

FrameRenderer::~FrameRenderer() = default;

std::shared_ptr<FrameRenderer::Prepared> FrameRenderer::prepare(const SnapshotAt& at) {
  if (at.version == 0) return capture_;
  std::unique_lock lock(mutex_);
  for (auto it = lru_.begin(); it != lru_.end(); ++it) {
    if (it->version != at.version) continue;
    lru_.splice(lru_.begin(), lru_, it);
    ++counts_.cache_hits;
    const auto ready = it->ready;
    lock.unlock();
    return ready.get();  // waits if another request is materialising it
  }
  std::promise<std::shared_ptr<Prepared>> promise;
  const std::uint64_t ticket = next_ticket_++;
  lru_.push_front({at.version, ticket, promise.get_future().share()});
  while (lru_.size() > options_.cache)
    lru_.pop_back();  // requests still reading an evicted table keep it alive until they end
  ++counts_.materializations;
  const auto ready = lru_.front().ready;
  lock.unlock();

  try {
    const std::lock_guard build(build_mutex_);
    const auto t0 = std::chrono::steady_clock::now();
    auto p = std::make_shared<Prepared>();
    p->table = std::make_shared<const ilf::Ilf>(at.snapshot.materialize());
    release_free_memory();  // the DCP worker's garbage since the last version, too
    const double secs =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    spdlog::debug("snapshot version {} materialised in {:.3f} s", at.version, secs);
    {
      const std::lock_guard relock(mutex_);
      counts_.materialize_seconds += secs;
    }
    promise.set_value(std::move(p));
  } catch (...) {
    {
      const std::lock_guard relock(mutex_);
      lru_.remove_if([&](const Entry& e) { return e.ticket == ticket; });  // the next one retries
    }
    promise.set_exception(std::current_exception());
  }
  return ready.get();
}

std::shared_ptr<const ilf::Ilf> FrameRenderer::table(const SnapshotAt& at) {
  return prepare(at)->table;
}

const ObjectRenderer& FrameRenderer::renderer(Prepared& p) {
  std::call_once(p.once, [&] {
    ObjectRenderOptions o;
    o.paths.max_depth = options_.max_depth;
    p.lit = std::make_unique<const ilf::IlfObjectRenderer>(device_, temporal_.room(), objects_,
                                                           p.table, o);
  });
  return p.lit->renderer();
}

void FrameRenderer::check(const FrameRequest& request, bool with_spp) const {
  if (!cameras_.contains(request.camera))
    throw std::invalid_argument("frames: no camera '" + request.camera + "'");
  if (request.width < 1 || request.height < 1 ||
      (with_spp && (request.spp < 1 || request.spp > options_.max_spp)) ||
      static_cast<std::uint64_t>(request.width) * static_cast<std::uint64_t>(request.height) >
          options_.max_pixels) {
    throw std::invalid_argument("frames: size or samples beyond the limits");
  }
  if (const auto& p = request.pose) {
    const bool finite = std::isfinite(p->eye.x) && std::isfinite(p->eye.y) &&
                        std::isfinite(p->eye.z) && std::isfinite(p->target.x) &&
                        std::isfinite(p->target.y) && std::isfinite(p->target.z);
    if (!finite || glm::length(p->target - p->eye) < 1e-6f ||
        (p->fov_y && !(*p->fov_y > 0.0f && *p->fov_y < std::numbers::pi_v<float>)))
      throw std::invalid_argument("frames: a camera pose needs finite eye != target, 0 < fov < pi");
  }
}

Camera FrameRenderer::camera(const FrameRequest& request) const {
  const Camera& named = cameras_.at(request.camera);
  if (!request.pose) return named;
  const CameraPose& p = *request.pose;
  // Up is the scene's +y unless the view looks straight along it.
  const Vec3 forward = glm::normalize(p.target - p.eye);
  const Vec3 up = std::abs(forward.y) > 0.999f ? Vec3(0.0f, 0.0f, -1.0f) : Vec3(0.0f, 1.0f, 0.0f);
  Camera moved = Camera::look_at(p.eye, p.target, up, p.fov_y.value_or(named.fov_y));
  moved.type = named.type;
  return moved;
}

RenderSettings FrameRenderer::settings(const FrameRequest& request) {
  RenderSettings s;
  s.width = request.width;
  s.height = request.height;
  s.seed = 1;  // deterministic: one version, one frame
  return s;
}

void FrameRenderer::run_passes(int spp, const std::function<bool()>& cancelled,
                               const std::function<void()>& add_one) {
  const auto t0 = std::chrono::steady_clock::now();
  // Pass by pass: the same samples, numbered alike, as one render of request.spp.
  for (int pass = 0; pass < spp; ++pass) {
    if (cancelled && cancelled()) {
      const std::lock_guard lock(mutex_);
      ++counts_.cancelled;
      throw FrameCancelled("frames: the client went away");
    }
    add_one();
  }
  const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const std::lock_guard lock(mutex_);
  ++counts_.frames;
  counts_.render_seconds += secs;
  for (std::size_t i = 0; i < FrameStats::kBuckets.size(); ++i) {
    if (secs <= FrameStats::kBuckets[i]) {
      ++counts_.buckets[i];
      break;
    }
  }
}

struct FrameRefinement::Work {
  Work(FrameRenderer& owner_, std::shared_ptr<FrameRenderer::Prepared> p, const Camera& camera,
       const RenderSettings& settings)
      : owner(owner_),
        prepared(std::move(p)),
        progressive(owner.renderer(*prepared), camera, settings) {}
  FrameRenderer& owner;
  std::shared_ptr<FrameRenderer::Prepared> prepared;  // keeps the table and renderer alive
  ProgressiveRender progressive;
};

FrameRefinement::FrameRefinement(std::unique_ptr<Work> work, std::int64_t version)
    : work_(std::move(work)), version_(version) {}
FrameRefinement::FrameRefinement(FrameRefinement&&) noexcept = default;
FrameRefinement::~FrameRefinement() = default;

void FrameRefinement::add_samples(const RenderPool::Slot&, int spp) {
  work_->progressive.add_samples(spp);
  const std::lock_guard lock(work_->owner.mutex_);
  ++work_->owner.counts_.refinement_passes;
}
int FrameRefinement::samples() const {
  return work_->progressive.samples();
}
Image FrameRefinement::image() const {
  return work_->progressive.image();
}

FrameRefinement FrameRenderer::refine(const RenderPool::Slot&, const SnapshotAt& at,
                                      const FrameRequest& request) {
  check(request, false);
  return FrameRefinement(std::make_unique<FrameRefinement::Work>(
                             *this, prepare(at), camera(request), settings(request)),
                         at.version);
}

Image FrameRenderer::render(const RenderPool::Slot&, const SnapshotAt& at,
                            const FrameRequest& request, const std::function<bool()>& cancelled) {
  check(request, true);
  const std::shared_ptr<Prepared> p = prepare(at);  // held while rendering: the cache may evict
  ProgressiveRender film(renderer(*p), camera(request), settings(request));
  run_passes(request.spp, cancelled, [&] { film.add_samples(1); });
  return film.image();
}

FrameLayers FrameRenderer::render_layers(const RenderPool::Slot&, const SnapshotAt& at,
                                         const FrameRequest& request,
                                         const std::function<bool()>& cancelled) {
  check(request, true);
  const std::shared_ptr<Prepared> p = prepare(at);
  ProgressiveLayers film(renderer(*p), camera(request), settings(request));
  run_passes(request.spp, cancelled, [&] { film.add_samples(1); });
  return film.layers();
}

FrameStats FrameRenderer::stats() const {
  FrameStats s;
  {
    const std::lock_guard lock(mutex_);
    s = counts_;
    s.cached = lru_.size();
    for (const Entry& e : lru_) {
      if (e.ready.wait_for(std::chrono::seconds(0)) != std::future_status::ready) continue;
      try {
        s.cached_bytes += e.ready.get()->table->memory_bytes();
      } catch (const std::exception&) {  // a failed build, about to be retried
      }
    }
  }
  s.scene_bytes = device_.memory_bytes();
  s.running = pool_.running();
  s.queued = pool_.queued();
  s.rejected = pool_.rejected();
  return s;
}

}  // namespace tilf::server
