#!/usr/bin/env bash
# The main job on the bundled sample: synthesise a waving-cloth shot with exact ground truth and
# score the trackers on it side by side (the nrt tracker joins the table once nrt-track exists).
set -euo pipefail
build=${1:-build}
out=${NRT_DEMO_DIR:-out/demo}
mkdir -p "$out"
"$build/bin/nrt-eval" --suite "$out" --scenes cloth
