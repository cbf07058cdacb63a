file(GLOB capture_test_sources CONFIGURE_DEPENDS *_test.cpp)
tilf_test(capture_tests SOURCES ${capture_test_sources} DEPS tilf::capture)
