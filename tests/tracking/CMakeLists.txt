file(GLOB tracking_test_sources CONFIGURE_DEPENDS *_test.cpp)
tilf_test(tracking_tests SOURCES ${tracking_test_sources} replay_harness.cpp
          DEPS tilf::tracking nlohmann_json::nlohmann_json opencv_core opencv_imgcodecs)
# Footage rendered, replayed and tracked against ground truth: slow, so Release only (label
# "accuracy", not "unit").
tilf_test(tracking_replay_tests SOURCES replay_accuracy.cpp replay_harness.cpp DEPS tilf::tracking
          LABELS accuracy)
