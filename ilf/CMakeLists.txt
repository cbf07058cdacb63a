tilf_module(ilf
  SOURCES
    src/metrics.cpp
  PUBLIC_DEPS tilf::render)
