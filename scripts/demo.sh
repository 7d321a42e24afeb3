#!/usr/bin/env bash
# The main job on the bundled sample: track the cloth from its marked texton, re-texture it,
# and score the track against the shot's exact ground truth beside OpenCV's LK.
set -euo pipefail
build=${1:-build}
bin="$build/bin"
sample=samples/cloth
out=${NRT_DEMO_DIR:-out/demo}
mkdir -p "$out/exr"
"$bin/nrt-track" "$sample/video.mp4" --texton "$(cat "$sample/init.txt")" --preset cloth \
  -o "$out/lattice.json" --overlay "$out/tracked.mp4"
"$bin/nrt-replace" "$sample/video.mp4" --lattice "$out/lattice.json" \
  --texture "$sample/texture.png" -o "$out/replaced.mp4" --exr "$out/exr/replaced.####.exr"
echo "== nrt-track against the ground truth"
"$bin/nrt-eval" "$sample/gt.json" "$out/lattice.json"
echo "== OpenCV LK on the same shot"
"$bin/nrt-eval" --baseline lk "$sample/video.mp4" "$sample/gt.json" -o "$out/lk.json" --quiet
echo "Outputs in $out: tracked.mp4 (lattice overlay), replaced.mp4, exr/ (RGBA, st.u/st.v, shading, matte)"
