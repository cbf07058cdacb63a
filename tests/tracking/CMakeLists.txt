tilf_test(tracking_tests SOURCES tag_detector_test.cpp DEPS tilf::tracking)
