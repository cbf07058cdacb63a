#pragma once
// Building the surface atlas (surface_atlas.hpp) from a probe set and the room geometry.
//
// 1. Charts: the room's triangles split along their longest edge until no edge is longer
//    than max_chart_edge, so that each chart's texel size can follow the probes' footprint.
// 2. Texel size per chart: the smallest footprint of a probe pixel on it (distance × pixel
//    angle, stretched by 1/√cos at grazing views) over texels_per_footprint, within
//    [min_texel, max_texel], coarser everywhere if the room would exceed max_texels.
// 3. Fusion: each texel's wall point takes the views of the probes that see it unoccluded
//    (Embree), weighted by (best footprint / footprint)^footprint_exponent, so the nearest,
//    most frontal views decide; views that read pixels a lamp covered are used only where no
//    other view exists (those texels are not "measured"); a view far brighter than the
//    others (a lamp no model stands for) is left out. On glossy surfaces the views first lose
//    their lobe's part: the material's lobe reflecting the light models towards each view,
//    times a per-texel scale fitted to the views' spread (the texel's `gloss`).
// 4. Holes: texels no probe sees take their chart neighbours' values (flagged kTexelFilled).
// 5. The distant map: what the probes see in directions that leave the room.
#include <tilf/ilf/surface_atlas.hpp>
#include <tilf/render/light_probe.hpp>
#include <tilf/render/progress.hpp>
#include <tilf/render/scene.hpp>

#include <cstdint>
#include <span>

namespace tilf::ilf {

struct AtlasOptions {
  float max_chart_edge = 1.0f;  // m
  float texels_per_footprint = 2.0f;
  float min_texel = 0.01f, max_texel = 0.5f;  // m
  // Charts no probe sees: DCP lights their texels one by one at their own wall points
  // (CaptureViews), so they are as fine as a shadow's edge needs, not as coarse as max_texel.
  float unseen_texel = 0.05f;  // m
  std::size_t max_texels = std::size_t{3} << 20;
  int views_per_texel = 4;
  float footprint_exponent = 8.0f;
  // Probe pixels whose footprint a light model covers are filled in from their neighbours;
  // the model's angular radius is widened by this many pixels, for its fitted position's error.
  float light_margin_pixels = 0.25f;
  int distant_height = 32;  // rows of the distant map
  // false: every surface fused as if it were Lambertian (the reference that shows what the
  // glossy lobes add).
  bool glossy_lobes = true;
  Progress* progress = nullptr;  // if set: the texels each fusing pass reads, expected and counted
};

struct AtlasReport {
  double seconds = 0.0;
  std::size_t charts = 0, texels = 0, read_texels = 0;
  std::size_t measured = 0;   // texels fused from clean views
  std::size_t lamp_only = 0;  // texels seen only through pixels a lamp covered
  // Of those, texels seen only through pixels a probe's mask marks unmeasured (LightProbe::
  // valid): unmeasured, their value a fill from measured neighbours, which DCP replaces.
  std::size_t masked_only = 0;
  std::size_t filled = 0;           // texels no probe sees
  std::uint64_t outlier_views = 0;  // views left out as far brighter than the others
  float texel_min = 0, texel_median = 0, texel_max = 0;  // m, over charts
  std::size_t bytes = 0;
  std::uint64_t rays = 0;
};

// room: the scene's surfaces (its lights are ignored: light_models stand in for them, as
// for the table). Throws std::invalid_argument for empty probes or non-lat-long images.
SurfaceAtlas build_surface_atlas(std::span<const LightProbe> probes, const Scene& room,
                                 std::span<const Light> light_models, const AtlasOptions& options,
                                 AtlasReport* report = nullptr);

}  // namespace tilf::ilf
