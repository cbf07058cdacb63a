#pragma once
// Frames at time t (GET /v1/frames, docs/api.md): the synthetic objects (`--objects`, or none:
// the room as the ILF shows it) rendered from a named camera, lit by the snapshot of the
// temporal ILF at t (render's ObjectRenderer through ilf's IlfObjectRenderer).
//
// A snapshot read entry by entry costs about 2.5x a lookup in a plain table, so each snapshot
// version is materialised once (Snapshot::materialize, ~0.5 s on a full capture) and frames
// render from that table. The last few versions are kept (LRU, keyed by the version = the last
// event id it includes); concurrent requests for one version share one materialisation, and
// materialisations run one at a time (each is parallel already), so memory stays at the cached
// tables plus one. Version 0 is the capture itself: never materialised, never evicted. ILF
// slices read the same tables.
//
// Renders are bounded by a RenderPool: max_renders at once, render_queue more waiting for a
// slot, further requests refused (FrameUnavailable → 503), so frames cannot take every request
// thread. A frame is deterministic: the same version, camera, size and spp give the same pixels.
#include <tilf/ilf/ilf.hpp>
#include <tilf/render/camera.hpp>
#include <tilf/render/embree.hpp>
#include <tilf/render/image.hpp>
#include <tilf/render/objects.hpp>
#include <tilf/server/temporal_ilf.hpp>

#include <array>
#include <condition_variable>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

namespace tilf {
class ObjectRenderer;
struct FrameLayers;
struct RenderSettings;
}  // namespace tilf

namespace tilf::server {

class PrometheusText;

struct FrameOptions {
  std::optional<std::filesystem::path> objects;  // objects JSON; unset: the room alone
  std::size_t max_pixels = 1920 * 1080;          // width × height of one frame
  int max_spp = 64;
  std::size_t max_renders = 2;   // frames rendering at once
  std::size_t render_queue = 4;  // frames waiting for a render slot; more get 503
  std::size_t cache = 4;         // materialised snapshot versions kept (besides the capture)
  int width = 640, height = 360, spp = 1;  // a request's defaults
  int max_depth = 16;                      // path bounces (as `tilf render ilf`)
};

// Where a moved camera stands and what it looks at (finite, eye != target).
struct CameraPose {
  Vec3 eye{0.0f}, target{0.0f, 0.0f, -1.0f};
  std::optional<float> fov_y;  // radians; unset: the named camera's
};

// No render slot (the pool and its queue are full), or the service is stopping.
class FrameUnavailable : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The frame's client went away: rendering stopped after the pass in progress.
class FrameCancelled : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// At most `slots` holders at once; up to `queue` callers wait for one, later ones are refused.
class RenderPool {
 public:
  RenderPool(std::size_t slots, std::size_t queue);

  class Slot {
   public:
    Slot() = default;
    explicit Slot(RenderPool* pool) : pool_(pool) {}
    Slot(Slot&& o) noexcept : pool_(std::exchange(o.pool_, nullptr)) {}
    Slot& operator=(Slot&& o) noexcept;
    ~Slot() { release(); }
    void release();

   private:
    RenderPool* pool_ = nullptr;
  };

  // Waits for a slot; throws FrameUnavailable when the queue is full or on stop().
  Slot acquire();
  // Refuses every waiting and later acquire(); slots held stay valid.
  void stop();

  std::size_t running() const;
  std::size_t queued() const;
  std::uint64_t rejected() const;

 private:
  const std::size_t slots_, queue_;
  mutable std::mutex mutex_;
  std::condition_variable freed_;
  std::size_t running_ = 0, queued_ = 0;
  std::uint64_t rejected_ = 0;
  bool stopped_ = false;
};

struct FrameRequest {
  std::string camera;                  // a name cameras() lists
  int width = 0, height = 0, spp = 0;  // within the FrameOptions' limits
  // The named camera moved (a viewer's orbit or pan): its type and field of view are kept.
  std::optional<CameraPose> pose;
};

struct FrameStats {
  static constexpr std::array<double, 12> kBuckets = {0.005, 0.01, 0.025, 0.05, 0.1,  0.25,
                                                      0.5,   1.0,  2.5,   5.0,  10.0, 30.0};
  std::uint64_t frames = 0;                              // rendered
  std::array<std::uint64_t, kBuckets.size()> buckets{};  // render seconds, not cumulative
  double render_seconds = 0.0;                           // sum over the frames
  std::uint64_t materializations = 0;                    // snapshot tables built (version ≥ 1)
  std::uint64_t cache_hits = 0;  // lookups of a version ≥ 1 that found it built or being built
  double materialize_seconds = 0.0;
  std::size_t cached = 0;        // versions in the cache
  std::size_t cached_bytes = 0;  // their tables' (Ilf::memory_bytes), once built
  std::int64_t scene_bytes =
      0;  // the object renderers' ray-tracing scenes (Embree), the capture's too
  std::size_t running = 0, queued = 0;
  std::uint64_t rejected = 0;           // refused for want of a slot
  std::uint64_t cancelled = 0;          // stopped because the client went away
  std::uint64_t refinement_passes = 0;  // passes of progressive frames (the stream)

  void write(PrometheusText& out) const;  // the tilf_frame* and tilf_snapshot_* families
};

class FrameRenderer;

// One frame refined pass by pass (GET /v1/frames/stream): holds its version's table and object
// renderer, so that the version's cache entry may be evicted meanwhile. Samples are numbered
// as in one render of the same total, so after n samples the image equals a frame of spp n.
class FrameRefinement {
 public:
  FrameRefinement(FrameRefinement&&) noexcept;
  ~FrameRefinement();
  // Adds spp samples per pixel under a slot of the pool (held for this pass only).
  void add_samples(const RenderPool::Slot& held, int spp);
  int samples() const;
  Image image() const;  // the mean so far
  std::int64_t version() const { return version_; }

 private:
  friend class FrameRenderer;
  struct Work;
  FrameRefinement(std::unique_ptr<Work> work, std::int64_t version);
  std::unique_ptr<Work> work_;
  std::int64_t version_ = 0;
};

class FrameRenderer {
 public:
  // Loads and checks the objects (SceneError naming the file and "objects[i]" / "catcher[i]"
  // when one leaves the capture region or names no room surface). temporal must outlive it.
  FrameRenderer(const TemporalIlf& temporal, const FrameOptions& options);
  ~FrameRenderer();
  FrameRenderer(const FrameRenderer&) = delete;
  FrameRenderer& operator=(const FrameRenderer&) = delete;

  // The snapshot's table (materialised once per version, cached; the capture for version 0).
  std::shared_ptr<const ilf::Ilf> table(const SnapshotAt& at);

  // Renders a frame of the snapshot (the table first, if not cached) one sample per pixel at a
  // time, asking `cancelled` between passes (FrameCancelled when it says so). The caller holds
  // one of pool()'s slots for the whole request, snapshot included, so that every expensive
  // read is bounded by the same pool. The request must be within the options' limits and name
  // a known camera (std::invalid_argument otherwise).
  Image render(const RenderPool::Slot& held, const SnapshotAt& at, const FrameRequest& request,
               const std::function<bool()>& cancelled = {});
  // The same frame's compositing layers (frame_layers.hpp; layers().frame is render()'s image).
  FrameLayers render_layers(const RenderPool::Slot& held, const SnapshotAt& at,
                            const FrameRequest& request,
                            const std::function<bool()>& cancelled = {});
  // A frame of the snapshot with no samples yet, to refine pass by pass (request.spp is not
  // used). Validates as render() does; the slot covers the table's materialisation.
  FrameRefinement refine(const RenderPool::Slot& held, const SnapshotAt& at,
                         const FrameRequest& request);
  // The camera a request renders from: the named one, moved to request.pose if set.
  Camera camera(const FrameRequest& request) const;

  // Cameras by name: the objects file's, then the room's (the objects' win on a clash).
  const std::map<std::string, Camera>& cameras() const { return cameras_; }
  // "main" if there is one, else the objects' first camera, else the room's ("" if none).
  const std::string& default_camera() const { return default_camera_; }
  const ObjectSet& objects() const { return objects_; }
  const FrameOptions& options() const { return options_; }

  RenderPool& pool() { return pool_; }
  void stop() { pool_.stop(); }
  FrameStats stats() const;

 private:
  struct Prepared;
  friend class FrameRefinement;
  std::shared_ptr<Prepared> prepare(const SnapshotAt& at);
  const ObjectRenderer& renderer(Prepared& p);
  // The request checked against the limits (spp too, unless the frame is refined pass by pass).
  void check(const FrameRequest& request, bool with_spp) const;
  static RenderSettings settings(const FrameRequest& request);
  // Runs add_one spp times, asking `cancelled` before each; counts the frame.
  void run_passes(int spp, const std::function<bool()>& cancelled,
                  const std::function<void()>& add_one);

  const TemporalIlf& temporal_;
  const FrameOptions options_;
  const EmbreeDevice device_;
  const ObjectSet objects_;
  std::map<std::string, Camera> cameras_;
  std::string default_camera_;
  RenderPool pool_;

  mutable std::mutex mutex_;  // the cache and the counters
  std::shared_ptr<Prepared> capture_;
  struct Entry;
  std::list<Entry> lru_;  // most recently used first
  std::uint64_t next_ticket_ = 0;
  std::mutex build_mutex_;  // one materialisation at a time
  FrameStats counts_;
};

}  // namespace tilf::server
