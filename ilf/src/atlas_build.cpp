#include <tilf/ilf/atlas_build.hpp>
#include <tilf/render/latlong.hpp>
#include <tilf/render/render_scene.hpp>

#include "probe_views.hpp"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace tilf::ilf {
namespace {

using detail::FilledProbe;

struct Triangle {
  Vec3 a, b, c;
  int surface;
};

// Longest-edge bisection until every edge is at most max_edge.
void split_triangle(const Triangle& t, float max_edge, std::vector<Triangle>& out) {
  std::vector<Triangle> stack{t};
  while (!stack.empty()) {
    const Triangle x = stack.back();
    stack.pop_back();
    const float ab = glm::length(x.b - x.a), bc = glm::length(x.c - x.b),
                ca = glm::length(x.a - x.c);
    const float longest = std::max({ab, bc, ca});
    if (longest <= max_edge) {
      out.push_back(x);
      continue;
    }
    if (longest == ab) {
      const Vec3 m = 0.5f * (x.a + x.b);
      stack.push_back({x.a, m, x.c, x.surface});
      stack.push_back({m, x.b, x.c, x.surface});
    } else if (longest == bc) {
      const Vec3 m = 0.5f * (x.b + x.c);
      stack.push_back({x.a, x.b, m, x.surface});
      stack.push_back({x.a, m, x.c, x.surface});
    } else {
      const Vec3 m = 0.5f * (x.c + x.a);
      stack.push_back({x.a, x.b, m, x.surface});
      stack.push_back({m, x.b, x.c, x.surface});
    }
  }
}

// A sphere as a latitude-longitude triangle mesh (the atlas is a triangle mesh throughout).
void tessellate_sphere(const Sphere& s, int surface, std::vector<Triangle>& out) {
  constexpr int kRings = 16, kSegments = 32;
  const auto point = [&](int ring, int seg) {
    const float theta = kPi * static_cast<float>(ring) / kRings;
    const float phi = 2.0f * kPi * static_cast<float>(seg) / kSegments;
    return s.center + s.radius * Vec3(std::sin(theta) * std::cos(phi), std::cos(theta),
                                      std::sin(theta) * std::sin(phi));
  };
  for (int r = 0; r < kRings; ++r) {
    for (int g = 0; g < kSegments; ++g) {
      const Vec3 p00 = point(r, g), p01 = point(r, g + 1), p10 = point(r + 1, g),
                 p11 = point(r + 1, g + 1);
      if (r > 0) out.push_back({p00, p01, p10, surface});
      if (r < kRings - 1) out.push_back({p01, p11, p10, surface});
    }
  }
}

// Step 1: charts, corner p0 opposite the longest edge so that right triangles fill their
// texel square's lower half; normals not yet oriented, sizes not yet chosen.
std::vector<AtlasChart> make_charts(const Scene& room, float max_edge) {
  std::vector<Triangle> tris;
  for (int s = 0; s < static_cast<int>(room.surfaces.size()); ++s) {
    const Surface& surface = room.surfaces[s];
    if (surface.is_sphere) {
      tessellate_sphere(surface.sphere, s, tris);
      continue;
    }
    const TriangleMesh& m = surface.mesh;
    for (const glm::uvec3& idx : m.indices) {
      if (idx.x >= m.positions.size() || idx.y >= m.positions.size() || idx.z >= m.positions.size())
        continue;
      const Triangle t{m.positions[idx.x], m.positions[idx.y], m.positions[idx.z], s};
      if (!is_finite(t.a) || !is_finite(t.b) || !is_finite(t.c)) continue;
      const float area = 0.5f * glm::length(glm::cross(t.b - t.a, t.c - t.a));
      if (!(area > 1e-10f)) continue;  // degenerate: no texels
      split_triangle(t, max_edge, tris);
    }
  }
  std::vector<AtlasChart> charts;
  charts.reserve(tris.size());
  for (const Triangle& t : tris) {
    const float ab = glm::length(t.b - t.a), bc = glm::length(t.c - t.b),
                ca = glm::length(t.a - t.c);
    Vec3 p0 = t.a, p1 = t.b, p2 = t.c;
    if (bc >= ab && bc >= ca) {
      p0 = t.a, p1 = t.b, p2 = t.c;
    } else if (ca >= ab) {
      p0 = t.b, p1 = t.c, p2 = t.a;
    } else {
      p0 = t.c, p1 = t.a, p2 = t.b;
    }
    AtlasChart c;
    c.p0 = p0;
    c.e1 = p1 - p0;
    c.e2 = p2 - p0;
    const Vec3 n = glm::cross(c.e1, c.e2);
    if (!(glm::length(n) > 0.0f)) continue;
    c.normal = glm::normalize(n);
    c.surface = t.surface;
    charts.push_back(c);
  }
  return charts;
}

// Step 2: each chart's side (the one more probes see) and texel size; returns the sizes.
std::vector<float> orient_and_size(std::vector<AtlasChart>& charts,
                                   std::span<const FilledProbe> probes, const RenderScene& scene,
                                   const Vec3& region_center, const AtlasOptions& o,
                                   std::atomic<std::uint64_t>& rays) {
  std::vector<float> texel(charts.size(), std::clamp(o.unseen_texel, o.min_texel, o.max_texel));
  const float eps = scene.epsilon();
  tbb::parallel_for(std::size_t{0}, charts.size(), [&](std::size_t ci) {
    AtlasChart& c = charts[ci];
    const Vec3 p1 = c.p0 + c.e1, p2 = c.p0 + c.e2;
    const Vec3 centroid = (c.p0 + p1 + p2) / 3.0f;
    const std::array<Vec3, 7> samples{centroid,
                                      centroid + 0.8f * (c.p0 - centroid),
                                      centroid + 0.8f * (p1 - centroid),
                                      centroid + 0.8f * (p2 - centroid),
                                      centroid + 0.8f * (0.5f * (c.p0 + p1) - centroid),
                                      centroid + 0.8f * (0.5f * (p1 + p2) - centroid),
                                      centroid + 0.8f * (0.5f * (p2 + c.p0) - centroid)};
    std::array<int, 2> seen{0, 0};  // visible views on the side of +normal, -normal
    std::array<float, 2> best{INFINITY, INFINITY};
    std::uint64_t cast = 0;
    for (const Vec3& y : samples) {
      for (const FilledProbe& fp : probes) {
        const Vec3 d = fp.probe.position - y;
        const float r = glm::length(d);
        if (!(r > 0.0f)) continue;
        const float cos_n = glm::dot(d, c.normal) / r;
        if (std::abs(cos_n) < 1e-3f) continue;
        const int side = cos_n > 0.0f ? 0 : 1;
        const Vec3 off = y + (side == 0 ? eps : -eps) * c.normal;
        ++cast;
        if (scene.occluded(fp.probe.position, off)) continue;
        ++seen[side];
        best[side] =
            std::min(best[side], detail::footprint(r, std::abs(cos_n), fp.probe.image.height));
      }
    }
    rays += cast;
    int side = seen[0] >= seen[1] ? 0 : 1;
    if (seen[0] == seen[1]) side = glm::dot(region_center - centroid, c.normal) >= 0.0f ? 0 : 1;
    if (side == 1) c.normal = -c.normal;
    if (std::isfinite(best[side]))
      texel[ci] = std::clamp(best[side] / o.texels_per_footprint, o.min_texel, o.max_texel);
  });
  return texel;
}

// Step 2 (cont.): texel counts, coarser everywhere until the room fits max_texels.
void assign_texels(std::vector<AtlasChart>& charts, std::vector<float>& texel,
                   std::size_t max_texels) {
  const auto count = [&](float scale) {
    std::uint64_t total = 0;
    for (std::size_t i = 0; i < charts.size(); ++i) {
      const float h = texel[i] * scale;
      const auto nu = static_cast<std::uint64_t>(std::ceil(glm::length(charts[i].e1) / h)) + 1;
      const auto nv = static_cast<std::uint64_t>(std::ceil(glm::length(charts[i].e2) / h)) + 1;
      total += std::clamp<std::uint64_t>(nu, 2, 65535) * std::clamp<std::uint64_t>(nv, 2, 65535);
    }
    return total;
  };
  float scale = 1.0f;
  for (std::uint64_t total = count(scale); total > max_texels && scale < 1e6f; total = count(scale))
    scale *= std::max(1.02f, std::sqrt(static_cast<float>(total) / max_texels));
  std::uint64_t first = 0;
  for (std::size_t i = 0; i < charts.size(); ++i) {
    texel[i] *= scale;
    AtlasChart& c = charts[i];
    // Cells of at most the texel size; one sample more than cells per side.
    c.nu = static_cast<std::uint32_t>(
        std::clamp<double>(std::ceil(glm::length(c.e1) / texel[i]) + 1, 2, 65535));
    c.nv = static_cast<std::uint32_t>(
        std::clamp<double>(std::ceil(glm::length(c.e2) / texel[i]) + 1, 2, 65535));
    c.first = first;
    first += static_cast<std::uint64_t>(c.nu) * c.nv;
  }
}

struct Fused {
  Rgb radiance{0.0f};
  float deviation = 0.0f;  // of the kept views' luminance, relative to their mean
  int views = 0, outliers = 0;
};

// Step 3a: one texel's views, weighted; with three or more, a view brighter than
// kOutlier × their median luminance is left out: a lamp no light model stands for, seen past
// the texel's wall point by one probe, would otherwise be painted on the wall (a pool's edge
// seen sharp beside blurred views differs by a few times at most).
Fused fuse_views(std::span<const Rgb> values, std::span<const float> weights) {
  constexpr float kOutlier = 8.0f;
  std::array<float, detail::kMaxViews> lum{};
  int n = 0;
  for (const Rgb& v : values)
    if (is_finite(v)) lum[n++] = luminance(glm::max(v, Rgb(0.0f)));
  float limit = INFINITY;
  if (n >= 3) {
    std::nth_element(lum.begin(), lum.begin() + n / 2, lum.begin() + n);
    limit = kOutlier * lum[n / 2] + 1e-6f;
  }
  Fused out;
  float wsum = 0.0f, lsum = 0.0f, l2sum = 0.0f;
  for (std::size_t q = 0; q < values.size(); ++q) {
    if (!is_finite(values[q]) || !(weights[q] > 0.0f)) continue;
    const Rgb v = glm::max(values[q], Rgb(0.0f));
    const float l = luminance(v);
    if (l > limit) {
      ++out.outliers;
      continue;
    }
    out.radiance += weights[q] * v;
    wsum += weights[q];
    lsum += weights[q] * l;
    l2sum += weights[q] * l * l;
    ++out.views;
  }
  if (!(wsum > 0.0f)) return Fused{Rgb(0.0f), 0.0f, 0, out.outliers};
  out.radiance /= wsum;
  const float mean = lsum / wsum;
  out.deviation = mean > 0.0f ? std::sqrt(std::max(l2sum / wsum - mean * mean, 0.0f)) / mean : 0.0f;
  return out;
}

// Step 3b, on glossy surfaces: the scale b of the lobe's part of a texel's views. Fits
// l = a + b·γ over the views (their luminance l and that of the lobe reflecting the light
// models towards each, γ) by weighted least squares, with b shrunk towards 1 (the material and
// the models as they are) where the views' γ differ too little to tell it from noise.
float fit_gloss(std::span<const Rgb> values, std::span<const float> weights,
                std::span<const Rgb> reflected) {
  constexpr float kShrink = 0.1f;  // γ spread, relative to the texel, that weighs as the prior
  float w = 0.0f, l = 0.0f, g = 0.0f;
  for (std::size_t q = 0; q < values.size(); ++q) {
    if (!is_finite(values[q]) || !(weights[q] > 0.0f)) continue;
    w += weights[q];
    l += weights[q] * luminance(values[q]);
    g += weights[q] * luminance(reflected[q]);
  }
  if (!(w > 0.0f)) return 1.0f;
  l /= w, g /= w;
  float cov = 0.0f, var = 0.0f;
  for (std::size_t q = 0; q < values.size(); ++q) {
    if (!is_finite(values[q]) || !(weights[q] > 0.0f)) continue;
    const float dg = luminance(reflected[q]) - g;
    cov += weights[q] * (luminance(values[q]) - l) * dg;
    var += weights[q] * dg * dg;
  }
  const float prior = kShrink * kShrink * std::max(l * l, 1e-12f);
  const float b = (cov / w + prior) / (var / w + prior);
  return std::isfinite(b) ? std::clamp(b, 0.0f, kMaxGloss) : 1.0f;
}

// The glossy surfaces of the room (their materials' lobes), in surface order.
std::vector<AtlasGloss> glossy_surfaces(const Scene& room) {
  std::vector<AtlasGloss> out;
  for (std::size_t s = 0; s < room.surfaces.size(); ++s) {
    const int m = room.surfaces[s].material;
    if (m < 0 || m >= static_cast<int>(room.materials.size()) || !room.materials[m]) continue;
    const auto lobe = room.materials[m]->glossy_lobe();
    if (!lobe) continue;
    AtlasGloss g;
    g.surface = static_cast<std::int32_t>(s);
    g.kind = lobe->kind;
    g.roughness = lobe->roughness;
    g.ior = lobe->ior;
    g.f0 = lobe->f0;
    out.push_back(g);
  }
  return out;
}

// A glossy texel's views less what the lobe reflects towards each (GlossTerms, read from the
// first pass's atlas), divided by the share of the base the coat lets out towards it; the
// texel's gloss fitted on the way (fit_gloss). Returns the gloss.
float remove_lobe(const SurfaceAtlas& first, std::uint32_t chart, const Vec3& y,
                  std::span<const Vec3> to_probe, std::span<const Light> light_models,
                  std::span<Rgb> values, std::span<const float> weights) {
  const std::size_t m = values.size();
  std::array<Rgb, detail::kMaxViews> reflected{}, transmitted{};
  transmitted.fill(Rgb(1.0f));
  for (std::size_t q = 0; q < m; ++q) {
    const auto terms = first.gloss_terms(chart, y, -to_probe[q], light_models);
    if (!terms) continue;
    const Rgb mirrored =
        terms->mirror_hit ? first.read(*terms->mirror_hit) : first.read_distant(terms->mirror);
    values[q] = glm::max(values[q] - terms->albedo * mirrored, Rgb(0.0f));
    reflected[q] = terms->lights;
    transmitted[q] = glm::max(terms->transmitted, Rgb(0.05f));
  }
  const float b = fit_gloss(values, weights, std::span(reflected).first(m));
  for (std::size_t q = 0; q < m; ++q)
    values[q] = glm::max(values[q] - b * reflected[q], Rgb(0.0f)) / transmitted[q];
  return b;
}

// Step 3: every read texel fused from the probes that see it. Without `first`, every chart as
// if it were Lambertian; with the first pass's atlas, the glossy charts again, each view less
// its lobe's part (remove_lobe), since what a glossy floor mirrors is the walls fused before.
void fuse_texels(SurfaceAtlas& atlas, std::span<const FilledProbe> probes, const RenderScene& scene,
                 std::span<const Light> light_models, const AtlasOptions& o,
                 const SurfaceAtlas* first, std::atomic<std::uint64_t>& rays,
                 std::atomic<std::uint64_t>& outliers_out, std::atomic<std::uint64_t>& masked_out) {
  if (first == nullptr) {
    const AtlasChart& last = atlas.charts.back();
    const std::size_t n = last.first + std::size_t{last.nu} * last.nv;
    atlas.radiance.assign(n, Rgb(0.0f));
    atlas.deviation.assign(n, 0.0f);
    atlas.views.assign(n, 0);
    atlas.flags.assign(n, 0);
    atlas.gloss.assign(atlas.glossy.empty() ? 0 : n, 0.0f);
  }
  std::vector<Vec3> positions;
  std::vector<int> heights;
  for (const FilledProbe& fp : probes) {
    positions.push_back(fp.probe.position);
    heights.push_back(fp.probe.image.height);
  }
  const auto clean = [&](int p, const Vec3& d) {
    const LightProbe& lp = probes[p].probe;
    return !detail::touches(probes[p].filled, lp.orientation, lp.image.width, lp.image.height, d);
  };
  tbb::enumerable_thread_specific<std::vector<detail::TexelCandidate>> scratch;
  if (o.progress != nullptr) {
    std::uint64_t texels = 0;
    for (std::uint32_t ci = 0; ci < atlas.charts.size(); ++ci)
      if (first == nullptr || first->glossy_chart(ci))
        texels += std::uint64_t{atlas.charts[ci].nu} * atlas.charts[ci].nv;
    o.progress->expect(texels);
  }
  tbb::parallel_for(std::size_t{0}, atlas.charts.size(), [&](std::size_t ci) {
    const auto chart = static_cast<std::uint32_t>(ci);
    if (first != nullptr && !first->glossy_chart(chart)) return;
    const AtlasChart& c = atlas.charts[ci];
    std::uint64_t cast = 0, outliers = 0, masked = 0;
    std::array<detail::ProbeView, detail::kMaxViews> chosen;
    for (std::uint32_t j = 0; j < c.nv; ++j) {
      for (std::uint32_t i = 0; i < c.nu; ++i) {
        if (!c.texel_read(i, j)) continue;
        const std::uint64_t t = c.first + static_cast<std::uint64_t>(j) * c.nu + i;
        atlas.flags[t] = kTexelRead;
        atlas.radiance[t] = Rgb(0.0f), atlas.deviation[t] = 0.0f, atlas.views[t] = 0;
        const Vec3 y = c.texel_point(i, j);
        bool measured = false;
        const int m = detail::select_texel_views(positions, heights, scene, y, c.normal,
                                                 o.views_per_texel, o.footprint_exponent,
                                                 scratch.local(), chosen, cast, clean, &measured);
        std::array<Rgb, detail::kMaxViews> values;
        std::array<float, detail::kMaxViews> weights;
        std::array<Vec3, detail::kMaxViews> to_probe;
        bool only_masked = !measured && m > 0;  // every view reads unmeasured pixels
        for (int q = 0; q < m; ++q) {
          const LightProbe& p = probes[chosen[q].probe].probe;
          to_probe[q] = glm::normalize(p.position - y);
          values[q] = p.radiance(-to_probe[q]);
          weights[q] = chosen[q].weight;
          only_masked = only_masked && detail::reads_masked(p, -to_probe[q]);
        }
        masked += only_masked;
        if (first != nullptr && m > 0)
          atlas.gloss[t] = remove_lobe(*first, chart, y, std::span(to_probe).first(m), light_models,
                                       std::span(values).first(m), std::span(weights).first(m));
        const Fused f = fuse_views(std::span(values).first(m), std::span(weights).first(m));
        outliers += f.outliers;
        if (f.views == 0) continue;  // a hole, filled in step 4
        atlas.radiance[t] = f.radiance;
        atlas.deviation[t] = f.deviation;
        atlas.views[t] = static_cast<std::uint8_t>(f.views);
        if (measured) atlas.flags[t] |= kTexelMeasured;
      }
    }
    rays += cast;
    outliers_out += outliers;
    masked_out += masked;
    if (o.progress != nullptr) o.progress->advance(std::uint64_t{c.nu} * c.nv);
  });
}

// Step 4: read texels without views take the mean of their valued neighbours in the chart,
// ring by ring; a chart no probe saw anywhere takes its surface's mean.
void fill_holes(SurfaceAtlas& atlas) {
  std::vector<Rgb> surface_sum;
  std::vector<double> surface_n;
  for (const AtlasChart& c : atlas.charts) {
    const auto s = static_cast<std::size_t>(std::max(c.surface, 0));
    if (s >= surface_sum.size()) surface_sum.resize(s + 1, Rgb(0.0f)), surface_n.resize(s + 1, 0);
    for (std::uint64_t t = c.first; t < c.first + std::uint64_t{c.nu} * c.nv; ++t) {
      if (atlas.views[t] > 0) surface_sum[s] += atlas.radiance[t], surface_n[s] += 1;
    }
  }
  tbb::parallel_for(std::size_t{0}, atlas.charts.size(), [&](std::size_t ci) {
    const AtlasChart& c = atlas.charts[ci];
    const auto at = [&](std::uint32_t i, std::uint32_t j) {
      return c.first + static_cast<std::uint64_t>(j) * c.nu + i;
    };
    std::vector<std::uint8_t> open(std::size_t{c.nu} * c.nv, 0);
    std::size_t holes = 0;
    for (std::uint32_t j = 0; j < c.nv; ++j)
      for (std::uint32_t i = 0; i < c.nu; ++i)
        if ((atlas.flags[at(i, j)] & kTexelRead) && atlas.views[at(i, j)] == 0)
          open[j * c.nu + i] = 1, ++holes;
    const std::size_t all = holes;
    std::size_t valued = 0;
    for (std::uint32_t j = 0; j < c.nv; ++j)
      for (std::uint32_t i = 0; i < c.nu; ++i)
        valued += (atlas.flags[at(i, j)] & kTexelRead) && !open[j * c.nu + i];
    if (valued == 0 && all > 0) {
      const auto s = static_cast<std::size_t>(std::max(c.surface, 0));
      const Rgb mean =
          surface_n[s] > 0 ? surface_sum[s] / static_cast<float>(surface_n[s]) : Rgb(0.0f);
      for (std::uint32_t j = 0; j < c.nv; ++j)
        for (std::uint32_t i = 0; i < c.nu; ++i)
          if (open[j * c.nu + i])
            atlas.radiance[at(i, j)] = mean, atlas.flags[at(i, j)] |= kTexelFilled;
      return;
    }
    while (holes > 0) {
      std::vector<std::pair<std::uint64_t, Rgb>> ring;
      for (std::uint32_t j = 0; j < c.nv; ++j) {
        for (std::uint32_t i = 0; i < c.nu; ++i) {
          if (!open[j * c.nu + i]) continue;
          Rgb sum(0.0f);
          int n = 0;
          for (int dj = -1; dj <= 1; ++dj) {
            for (int di = -1; di <= 1; ++di) {
              const auto ii = static_cast<std::int64_t>(i) + di;
              const auto jj = static_cast<std::int64_t>(j) + dj;
              if (ii < 0 || jj < 0 || ii >= c.nu || jj >= c.nv) continue;
              const auto q = at(static_cast<std::uint32_t>(ii), static_cast<std::uint32_t>(jj));
              if ((atlas.flags[q] & kTexelRead) && !open[jj * c.nu + ii])
                sum += atlas.radiance[q], ++n;
            }
          }
          if (n > 0) ring.emplace_back(at(i, j), sum / static_cast<float>(n));
        }
      }
      if (ring.empty()) break;
      for (const auto& [t, v] : ring) {
        atlas.radiance[t] = v;
        atlas.flags[t] |= kTexelFilled;
        open[(t - c.first)] = 0;
      }
      holes -= ring.size();
    }
  });
}

// Step 5: the mean of the probes' views that leave the room, per direction.
Image distant_map(std::span<const FilledProbe> probes, const RenderScene& scene, int height,
                  std::atomic<std::uint64_t>& rays) {
  const int h = std::clamp(height, 1, 1024), w = 2 * h;
  Image img(w, h);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      const Vec3 dir = latlong_direction(Vec2((x + 0.5f) / w, (y + 0.5f) / h));
      Rgb sum(0.0f);
      int n = 0;
      for (const FilledProbe& fp : probes) {
        if (scene.intersect(Ray{fp.probe.position, dir, 0.0f, INFINITY})) continue;
        sum += fp.probe.radiance(dir);
        ++n;
      }
      img.at(x, y) = n > 0 && is_finite(sum) ? sum / static_cast<float>(n) : Rgb(0.0f);
    }
  });
  rays += static_cast<std::uint64_t>(w) * h * probes.size();
  return img;
}

}  // namespace

SurfaceAtlas build_surface_atlas(std::span<const LightProbe> probes, const Scene& room,
                                 std::span<const Light> light_models, const AtlasOptions& options,
                                 AtlasReport* report) {
  if (probes.empty()) throw std::invalid_argument("surface atlas: no probes");
  for (const LightProbe& p : probes) {
    if (p.image.width <= 0 || p.image.width != 2 * p.image.height)
      throw std::invalid_argument("probe " + std::to_string(p.id) +
                                  ": image must be lat-long with width = 2 x height");
    if (!p.valid.empty() && p.valid.size() != p.image.size())
      throw std::invalid_argument("probe " + std::to_string(p.id) + ": mask has " +
                                  std::to_string(p.valid.size()) + " pixels, its image " +
                                  std::to_string(p.image.size()));
  }
  const auto t0 = std::chrono::steady_clock::now();
  Scene geometry = room;  // the room's surfaces with the light models as emitters
  geometry.lights.assign(light_models.begin(), light_models.end());
  const EmbreeDevice device;
  const RenderScene scene(device, std::move(geometry));
  std::vector<FilledProbe> filled(probes.size());
  tbb::parallel_for(std::size_t{0}, probes.size(), [&](std::size_t i) {
    filled[i] = detail::without_lights(probes[i], light_models, options.light_margin_pixels);
  });
  std::atomic<std::uint64_t> rays{0}, outliers{0}, masked{0};

  SurfaceAtlas atlas;
  atlas.charts = make_charts(room, std::max(options.max_chart_edge, 1e-3f));
  std::vector<float> texel =
      orient_and_size(atlas.charts, filled, scene,
                      0.5f * (room.capture_region.lo + room.capture_region.hi), options, rays);
  assign_texels(atlas.charts, texel, std::max<std::size_t>(options.max_texels, 1));
  if (!atlas.charts.empty()) {
    if (options.glossy_lobes) atlas.glossy = glossy_surfaces(room);
    fuse_texels(atlas, filled, scene, light_models, options, nullptr, rays, outliers, masked);
  }
  fill_holes(atlas);
  atlas.distant = distant_map(filled, scene, options.distant_height, rays);
  if (!atlas.glossy.empty()) {  // 3c: the glossy charts again, against the first pass
    const SurfaceAtlas first = atlas.with_radiance(atlas.radiance);
    std::atomic<std::uint64_t> again{0}, masked_again{0};  // the first pass counted them
    fuse_texels(atlas, filled, scene, light_models, options, &first, rays, again, masked_again);
    fill_holes(atlas);
  }
  // A hole on a glossy surface reflects as the material and the light models predict.
  for (std::size_t t = 0; t < atlas.gloss.size(); ++t)
    if (atlas.flags[t] & kTexelFilled) atlas.gloss[t] = 1.0f;
  atlas.prepare();

  if (report != nullptr) {
    AtlasReport r;
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.charts = atlas.charts.size();
    r.texels = atlas.texel_count();
    for (const std::uint8_t f : atlas.flags) {
      if (!(f & kTexelRead)) continue;
      ++r.read_texels;
      if (f & kTexelMeasured)
        ++r.measured;
      else if (f & kTexelFilled)
        ++r.filled;
      else
        ++r.lamp_only;
    }
    if (!texel.empty()) {
      std::vector<float> sorted = texel;
      std::sort(sorted.begin(), sorted.end());
      r.texel_min = sorted.front();
      r.texel_median = sorted[sorted.size() / 2];
      r.texel_max = sorted.back();
    }
    r.bytes = atlas.memory_bytes();
    r.rays = rays.load();
    r.outlier_views = outliers.load();
    r.masked_only = masked.load();
    *report = r;
  }
  return atlas;
}

}  // namespace tilf::ilf
