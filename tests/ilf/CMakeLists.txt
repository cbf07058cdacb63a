tilf_test(ilf_tests SOURCES metrics_test.cpp DEPS tilf::ilf)
