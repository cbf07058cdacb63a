# Run at build time (POST_BUILD of each test binary): lists the binary's GoogleTest suites and
# writes a CTest file with one test per suite ("Suite" runs --gtest_filter=Suite.*).
# One process per suite rather than per test: a test binary links OpenCV, Embree and libcamera,
# whose loading costs 0.2–0.6 s per process (more under ASan), and a suite's tests share their
# fixtures' set-up within the process.
# Inputs: TEST_EXECUTABLE, CTEST_FILE, TEST_LABELS, TEST_ENVIRONMENT, TEST_WORKING_DIRECTORY.
execute_process(COMMAND "${TEST_EXECUTABLE}" --gtest_list_tests
                OUTPUT_VARIABLE listing RESULT_VARIABLE rc TIMEOUT 60)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "${TEST_EXECUTABLE} --gtest_list_tests failed (${rc}):\n${listing}")
endif()
string(REPLACE "\n" ";" lines "${listing}")
set(content "")
foreach(line IN LISTS lines)
  # Suites start in column 0 and end with '.', typed ones followed by "  # TypeParam = ...".
  if(line MATCHES "^([A-Za-z0-9_/]+)\\.( .*)?$")
    set(suite "${CMAKE_MATCH_1}")
    string(APPEND content
           "add_test([==[${suite}]==] [==[${TEST_EXECUTABLE}]==] [==[--gtest_filter=${suite}.*]==])\n"
           "set_tests_properties([==[${suite}]==] PROPERTIES LABELS [==[${TEST_LABELS}]==]"
           " ENVIRONMENT [==[${TEST_ENVIRONMENT}]==]"
           " WORKING_DIRECTORY [==[${TEST_WORKING_DIRECTORY}]==])\n")
  endif()
endforeach()
file(WRITE "${CTEST_FILE}" "${content}")
