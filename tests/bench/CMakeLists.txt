# Benchmarks are built by default and run by hand: build/tests/bench/<name>.
function(tilf_bench name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} benchmark::benchmark_main tilf_options)
  tilf_reuse_pch(${name})
endfunction()

tilf_bench(bench_embree SOURCES embree_bench.cpp DEPS tilf::render TBB::tbb)
tilf_bench(bench_render SOURCES render_bench.cpp DEPS tilf::render tilf::capture TBB::tbb)
target_compile_definitions(bench_render PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_bench(bench_slf SOURCES slf_bench.cpp DEPS tilf::ilf tilf::capture)
target_compile_definitions(bench_slf PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_bench(bench_ilf SOURCES ilf_bench.cpp DEPS tilf::ilf tilf::capture TBB::tbb)
target_compile_definitions(bench_ilf PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_bench(bench_tracking SOURCES tracking_bench.cpp DEPS tilf::tracking nlohmann_json::nlohmann_json)
target_compile_definitions(bench_tracking PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_bench(bench_dcp SOURCES dcp_bench.cpp DEPS tilf::ilf tilf::capture)
target_compile_definitions(bench_dcp PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# Accuracy against new captures: its own main (CSV + PNG plot), not a Google Benchmark.
add_executable(bench_dcp_accuracy dcp_accuracy_bench.cpp)
target_link_libraries(bench_dcp_accuracy PRIVATE tilf::ilf tilf::capture CLI11::CLI11 opencv_core
                                                 opencv_imgproc opencv_imgcodecs tilf_options)
target_compile_definitions(bench_dcp_accuracy PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_reuse_pch(bench_dcp_accuracy)
tilf_bench(bench_render_ilf SOURCES render_ilf_bench.cpp DEPS tilf::ilf tilf::capture TBB::tbb)
target_compile_definitions(bench_render_ilf PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The service over loopback HTTP: its own main (open-loop load, percentiles), not a Google Benchmark.
add_executable(bench_http http_bench.cpp)
target_link_libraries(bench_http PRIVATE tilf::server tilf::capture PkgConfig::HTTPLIB tilf_options)
target_compile_definitions(bench_http PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_reuse_pch(bench_http)
# The timeline's cost against its length (10^3 to 10^6 events): its own main.
add_executable(bench_timeline timeline_bench.cpp)
target_link_libraries(bench_timeline PRIVATE tilf::server tilf::capture tilf_options)
target_compile_definitions(bench_timeline PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_reuse_pch(bench_timeline)
# Static ILF accuracy at held-out points, table against atlas: its own main, not a Google Benchmark.
add_executable(bench_ilf_accuracy ilf_accuracy_bench.cpp)
target_link_libraries(bench_ilf_accuracy PRIVATE tilf::ilf tilf::capture CLI11::CLI11 tilf_options)
target_compile_definitions(bench_ilf_accuracy PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_reuse_pch(bench_ilf_accuracy)
# Real probe capture end to end: the ILF from simulated-camera probes against the ILF from ideal
# probes at held-out points. Its own main.
add_executable(bench_probe_capture probe_capture_bench.cpp)
target_link_libraries(bench_probe_capture PRIVATE tilf::ilf tilf::capture CLI11::CLI11 tilf_options)
target_compile_definitions(bench_probe_capture PRIVATE TILF_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
tilf_reuse_pch(bench_probe_capture)
# bench_http's streams phase as a test (5 s): 100 SSE clients and the posters, all from
# 127.0.0.1, each get every change (the service's per-address connection limit once made the
# posts fail and the streams wait for ever). It exits 1 when a stream misses a change.
add_test(NAME bench_http_streams
         COMMAND bench_http --rates 100 --seconds 0.5 --streams 100 --frames 0)
set_tests_properties(bench_http_streams PROPERTIES LABELS smoke TIMEOUT 120)
