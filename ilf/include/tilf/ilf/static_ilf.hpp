#pragma once
// The whole static pipeline of DESIGN.md §4 in one call: the direct lights extracted from the
// probes (SLF) and matched to the scene's lights, then the table built with them as models.
#include <tilf/ilf/build.hpp>
#include <tilf/ilf/slf.hpp>

namespace tilf::ilf {

struct StaticIlf {
  Ilf ilf;
  std::vector<FittedLight> fits;
  SlfReport slf;
  BuildReport build;
};

StaticIlf build_static_ilf(std::span<const LightProbe> probes, const Scene& room,
                           const BuildOptions& options, const SlfOptions& slf = {});

}  // namespace tilf::ilf
