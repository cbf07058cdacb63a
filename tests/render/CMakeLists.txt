file(GLOB render_test_sources CONFIGURE_DEPENDS *_test.cpp)
tilf_test(render_tests SOURCES ${render_test_sources} DEPS tilf::render)
