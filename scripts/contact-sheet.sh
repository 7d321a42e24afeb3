#!/usr/bin/env bash
# Before/after contact sheet of the editing stage for one nrt-synth scene: rows are frames
# (start, middle, end), columns are the input, nrt-replace's output (ground-truth lattice),
# nrt-synth's ground-truth replacement, and nrt-superimpose's text.
#
#   scripts/contact-sheet.sh [SCENE] [OUT.png] [BUILD_DIR]
#   scripts/contact-sheet.sh cloth out/contact-cloth.png build
set -euo pipefail
scene=${1:-cloth}
out=${2:-out/contact-$scene.png}
build=${3:-build}
bin="$build/bin"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$(dirname "$out")"

# A colourful replacement tile with sharp edges (so geometry errors would show).
oiiotool --pattern fill:topleft=0.9,0.2,0.1:topright=0.1,0.8,0.2:bottomleft=0.1,0.3,0.9:bottomright=0.95,0.9,0.2 64x64 3 \
  --pattern checker:width=16:height=16:color1=0.15,0.15,0.15:color2=1,1,1 64x64 3 --mul \
  -o "$work/texture.png"

"$bin/nrt-synth" --scene "$scene" --frames 30 --replace-texture "$work/texture.png" -q -o "$work/shot"
"$bin/nrt-replace" "$work/shot/video.mp4" --lattice "$work/shot/gt.json" --texture "$work/texture.png" \
  -q -o "$work/replaced.mp4"
"$bin/nrt-superimpose" "$work/shot/video.mp4" --lattice "$work/shot/gt.json" --text NRT --at -2,-1 \
  --height 2 --color "#ffd020" -q -o "$work/text.mp4"

tiles=()
for n in 0 15 29; do
  for clip in shot/video replaced shot/replaced text; do
    png="$work/$(echo "$clip" | tr / _).$n.png"
    ffmpeg -nostdin -v error -y -i "$work/$clip.mp4" -vf "select=eq(n\,$n)" -vframes 1 "$png"
    tiles+=("$png")
  done
done
oiiotool "${tiles[@]}" --mosaic:pad=4 4x3 -o "$out"
echo "$out: columns input | nrt-replace | ground truth | nrt-superimpose; rows frames 0, 15, 29"
