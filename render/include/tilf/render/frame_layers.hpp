#pragma once
// Compositing outputs of a frame of synthetic objects in a captured room (docs/rendering.md,
// "Compositing"), accumulated from the very samples of the ordinary frame: the objects'
// colour premultiplied by their coverage (alpha), the catcher's shadow/light matte, and the
// objects' direct and indirect light and the catcher's difference as separate layers.
//
// The compositing equation, over a background B (a plate from the same camera, or the ILF's
// own view of the room): C = objects + (1 − alpha) · matte · B. With one sample per pixel and B
// the ILF's view, C is the ordinary frame (up to float rounding).
#include <tilf/render/camera.hpp>
#include <tilf/render/image.hpp>
#include <tilf/render/image_io.hpp>
#include <tilf/render/object_renderer.hpp>
#include <tilf/render/renderer.hpp>

#include <vector>

namespace tilf {

struct FrameLayers {
  Image frame;               // the ordinary frame
  Image objects;             // the objects, premultiplied: their samples' sum over all samples
  std::vector<float> alpha;  // per pixel: the share of samples that see an object
  Image direct, indirect;    // objects = direct + indirect (light models straight / the rest)
  // Per channel, over the samples that see no object: what the frame shows over what the
  // capture shows there (the ILF's view; a light's emitter). Below 1 in a shadow, above 1 in
  // light the objects bounce; 1 where the objects change nothing, and where the capture is black.
  Image matte;
  // Over the same samples: what the frame shows minus what the capture shows, over all samples
  // (the additive form of the matte: objects + (1 − alpha) · B + difference for B the ILF's view).
  Image difference;

  int width() const { return frame.width; }
  int height() const { return frame.height; }
};

// Layers refined pass by pass, as ProgressiveRender refines a frame (the same samples, so
// layers().frame equals its image bit for bit).
class ProgressiveLayers {
 public:
  ProgressiveLayers(const ObjectRenderer& renderer, const Camera& camera,
                    const RenderSettings& settings);

  void add_samples(int spp);
  int samples() const { return samples_; }
  FrameLayers layers() const;
  const RayCounts& ray_counts() const { return counts_; }

 private:
  struct Sums {
    glm::dvec3 frame{0.0}, objects{0.0}, direct{0.0};
    glm::dvec3 shown{0.0}, room{0.0};  // over the samples that see no object
    double covered = 0.0;              // samples that see an object
  };
  const ObjectRenderer& renderer_;
  Camera camera_;
  RenderSettings settings_;
  std::vector<Sums> sums_;
  int samples_ = 0;
  RayCounts counts_;
};

// C = objects + (1 − alpha) · matte · background; the background must have the layers' size
// (std::invalid_argument otherwise).
Image composite_over(const FrameLayers& layers, const Image& background);

// The layers as EXR channels: R, G, B, A (the objects and their alpha), matte.{R,G,B},
// direct.{R,G,B}, indirect.{R,G,B}, difference.{R,G,B}, frame.{R,G,B}, and composite.{R,G,B}
// when a composite is given.
std::vector<ExrChannel> exr_channels(const FrameLayers& layers, const Image* composite = nullptr);

}  // namespace tilf
