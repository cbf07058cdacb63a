#include <tilf/ilf/static_ilf.hpp>

namespace tilf::ilf {

StaticIlf build_static_ilf(std::span<const LightProbe> probes, const Scene& room,
                           const BuildOptions& options, const SlfOptions& slf) {
  StaticIlf out;
  out.fits = extract_lights(probes, slf, &out.slf);
  match_lights(out.fits, room.lights);
  drop_reflections(out.fits, room, &out.slf);         // the atlas draws reflections from the lamps
  confine_lights(out.fits, room.bounds(), &out.slf);  // DCP could not light one outside the room
  std::vector<Light> models;
  for (const FittedLight& f : out.fits)
    models.push_back(f.model);
  out.ilf = build_ilf(probes, room, std::move(models), options, &out.build);
  return out;
}

}  // namespace tilf::ilf
