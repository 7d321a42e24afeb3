#!/usr/bin/env bash
# Regenerates the bundled sample shot (deterministic): a waving checkerboard cloth with exact
# ground truth, and the replacement texture the demo puts on it.
#   samples/regenerate.sh [BUILD_DIR]
set -euo pipefail
build=${1:-build}
here=$(cd "$(dirname "$0")" && pwd)
"$build/bin/nrt-synth" --scene cloth --size 480x272 --frames 30 --crf 20 -o "$here/cloth" --quiet
oiiotool --pattern fill:topleft=0.9,0.2,0.1:topright=0.1,0.8,0.2:bottomleft=0.1,0.3,0.9:bottomright=0.95,0.9,0.2 64x64 3 \
  --pattern checker:width=16:height=16:color1=0.15,0.15,0.15:color2=1,1,1 64x64 3 --mul \
  -o "$here/cloth/texture.png"
