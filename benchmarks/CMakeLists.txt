# Google Benchmark programs; the full benchmark suite is scripts/run-benchmarks.sh.
