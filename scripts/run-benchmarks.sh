#!/usr/bin/env bash
# The full benchmark suite (minutes): the standard nrt-synth suite scored for every tracker
# side by side (nrt, OpenCV LK, OpenCV DIS), and the Google Benchmark timing programs.
#
# usage: scripts/run-benchmarks.sh [BUILD_DIR] [OUT_DIR]
set -euo pipefail
build=${1:-build}
out=${2:-out/bench}
mkdir -p "$out"
echo "== Standard suite (640x360, 60 frames, all scenes) -> $out/suite"
"$build/bin/nrt-eval" --suite "$out/suite" --quiet | tee "$out/suite.txt"
"$build/bin/nrt-eval" --suite "$out/suite" --quiet --json > "$out/suite.json"
for program in "$build"/bin/*_benchmark; do
  [ -x "$program" ] || continue
  name=$(basename "$program")
  echo "== $name"
  "$program" --benchmark_out="$out/$name.json" --benchmark_out_format=json | tee "$out/$name.txt"
done
