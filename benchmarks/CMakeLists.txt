# Google Benchmark programs; the full benchmark suite is scripts/run-benchmarks.sh.
add_executable(tracking_benchmark tracking_benchmark.cc)
target_link_libraries(tracking_benchmark PRIVATE nrt::core nrt::synth opencv_video benchmark::benchmark nrt_warnings)
add_executable(editing_benchmark editing_benchmark.cc)
target_link_libraries(editing_benchmark PRIVATE nrt::editing benchmark::benchmark nrt_warnings)
