tilf_test(ilf_tests
  SOURCES metrics_test.cpp tilf_file_test.cpp layout_test.cpp ilf_file_test.cpp slf_test.cpp
          dcp_test.cpp
  DEPS tilf::ilf tilf::capture ZLIB::ZLIB)
# Against path-traced ground truth: slow, so Release only (label "accuracy", not "unit").
tilf_test(ilf_accuracy_tests SOURCES ilf_accuracy_test.cpp dcp_accuracy_test.cpp slf_accuracy_test.cpp DEPS tilf::ilf tilf::capture LABELS accuracy)
