tilf_test(capture_tests SOURCES v4l2_device_test.cpp libcamera_test.cpp DEPS tilf::capture)
