tilf_test(ilf_tests SOURCES metrics_test.cpp tilf_file_test.cpp DEPS tilf::ilf ZLIB::ZLIB)
