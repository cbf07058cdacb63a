tilf_test(ilf_tests
  SOURCES metrics_test.cpp tilf_file_test.cpp layout_test.cpp ilf_file_test.cpp slf_test.cpp
          dcp_test.cpp object_render_test.cpp build_test.cpp
          atlas_test.cpp temporal_ilf_test.cpp
  DEPS tilf::ilf tilf::capture ZLIB::ZLIB)
# Against path-traced ground truth: slow, so Release only (label "accuracy", not "unit").
tilf_test(ilf_accuracy_tests SOURCES ilf_accuracy_test.cpp dcp_accuracy_test.cpp slf_accuracy_test.cpp DEPS tilf::ilf tilf::capture LABELS accuracy)
# Objects lit by the ILF against full path traces of the room with them (each test < 60 s).
tilf_test(render_ilf_accuracy_tests SOURCES render_ilf_accuracy_test.cpp DEPS tilf::ilf tilf::capture LABELS accuracy)
