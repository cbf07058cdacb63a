tilf_test(render_tests
  SOURCES embree_test.cpp image_io_test.cpp
  DEPS tilf::render)
