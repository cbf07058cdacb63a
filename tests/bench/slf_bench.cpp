// Source-light-field position error against probe baseline (the error-vs-baseline study of
// the source thesis): for the lights of simple-room and studio, 2 x 1 x 2 probes on a square of
// side `baseline` centred on the capture region's centre (all at its centre height) are
// path-traced (128 x 64, 64 spp, direct light only: the lights are seen directly), the lights
// extracted and matched to the scene's, and the fitted position's distance from the truth
// printed as CSV, the mean over three noise seeds:
//   scene,light,baseline_m,probes,error_m,error_pct_room
// probes is how many of the 4 probes the fit rests on; a light no two probes see (or whose rays
// spread less than a pixel) has probes = 0 and error nan: simple-room's 30° spot leaves probes
// more than ~1.1 m off its axis in the dark. A fit more than 10 % of the room from every light
// is listed as light "(spurious)", its error the distance to the nearest light (e.g. the floor
// under the spot, lit, taken for a light by probes that cannot see the spot itself).
// Run: build/<dir>/tests/bench/bench_slf [width spp seeds]
#include <tilf/capture/synthetic_capture.hpp>
#include <tilf/ilf/slf.hpp>
#include <tilf/render/scene_loader.hpp>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <string>
#include <vector>

namespace {

using namespace tilf;

struct Settings {
  int width = 128;
  int spp = 64;
  int seeds = 3;
};

void study(const std::string& name, const std::vector<float>& baselines, const Settings& s) {
  const EmbreeDevice device;
  const RenderScene rs(
      device, load_scene(std::string(TILF_SOURCE_DIR) + "/deploy/scenes/" + name + "/scene.json"));
  const BlackIncidentLight black;
  PathTracerOptions opt;
  opt.max_depth = 1;
  const PathTracer tracer(rs, black, opt);
  const Scene& scene = rs.scene();
  const Vec3 e = scene.bounds().extent();
  const float room = std::max({e.x, e.y, e.z});
  const Vec3 centre = 0.5f * (scene.capture_region.lo + scene.capture_region.hi);

  for (const float b : baselines) {
    std::map<std::string, double> sum;
    std::map<std::string, int> found, probes;
    for (int seed = 1; seed <= s.seeds; ++seed) {
      std::vector<LightProbe> set;
      for (const float dz : {-0.5f, 0.5f}) {
        for (const float dx : {-0.5f, 0.5f}) {
          LightProbe p;
          p.id = static_cast<int>(set.size());
          p.position = centre + Vec3(dx * b, 0.0f, dz * b);
          const capture::ProbeSettings ps{s.width, s.width / 2, s.spp,
                                          static_cast<std::uint64_t>(seed)};
          p.image = capture::render_probe(tracer, p.position, ps, set.size());
          set.push_back(std::move(p));
        }
      }
      std::vector<ilf::FittedLight> fits = ilf::extract_lights(set);
      // A fit farther than 10 % of the room from every light is not that light: report it as
      // spurious rather than let it stand for a light the probes did not see.
      ilf::match_lights(fits, scene.lights, 0.1f * room);
      for (const ilf::FittedLight& f : fits) {
        if (f.matched_id.empty()) {
          float nearest = INFINITY;
          for (const Light& l : scene.lights)
            nearest = std::min(nearest, glm::length(f.model.position - l.position));
          sum["(spurious)"] += nearest;
          ++found["(spurious)"];
          probes["(spurious)"] = f.observations;
          continue;
        }
        const Light* truth = scene.find_light(f.matched_id);
        sum[f.matched_id] += glm::length(f.model.position - truth->position);
        ++found[f.matched_id];
        probes[f.matched_id] = f.observations;
      }
    }
    std::vector<std::string> ids;
    for (const Light& l : scene.lights)
      ids.push_back(l.id);
    if (found.count("(spurious)") > 0) ids.push_back("(spurious)");
    for (const std::string& id : ids) {
      const int n = found[id];
      const double err = n > 0 ? sum[id] / n : NAN;
      std::printf("%s,%s,%.3f,%d,%.4f,%.3f\n", name.c_str(), id.c_str(), b, n > 0 ? probes[id] : 0,
                  err, 100.0 * err / room);
    }
    std::fflush(stdout);
  }
}

}  // namespace

int main(int argc, char** argv) {
  Settings s;
  if (argc > 1) s.width = std::atoi(argv[1]);
  if (argc > 2) s.spp = std::atoi(argv[2]);
  if (argc > 3) s.seeds = std::atoi(argv[3]);
  if (s.width < 4 || s.width % 2 != 0 || s.spp < 1 || s.seeds < 1) {
    std::fprintf(stderr, "usage: bench_slf [width (even) spp seeds]\n");
    return 2;
  }
  const std::vector<float> baselines{0.125f, 0.25f, 0.5f, 1.0f, 1.5f, 2.0f};
  std::printf("scene,light,baseline_m,probes,error_m,error_pct_room\n");
  study("simple-room", baselines, s);
  study("studio", baselines, s);
  return 0;
}
