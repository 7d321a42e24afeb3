#!/usr/bin/env bash
# Reduced accuracy suite with floors, run by CTest (label "accuracy") on every CI run, so a
# regression in detection or tracking fails CI. Renders short nrt-synth shots, runs nrt-detect
# and nrt-track, scores them with nrt-eval beside the LK baseline, and checks each metric
# against a floor. Floors sit a margin below (or above, for errors) what the tools measure
# today; the issue targets are checked by the full suite (scripts/run-benchmarks.sh).
#
# usage: accuracy_check.sh TOOLS_DIR WORK_DIR
set -euo pipefail
tools=$1
work=$2
mkdir -p "$work"
failures=0

metric() {  # metric JSON_FILE NAME -> value
  python3 -c "import json,sys; print(json.load(open(sys.argv[1]))[sys.argv[2]])" "$1" "$2"
}
check() {  # check LABEL VALUE OP LIMIT; a limit of "-" means no floor for that metric yet
  if [ "$4" = "-" ]; then
    printf '  --    %-34s %8.4f (no floor)\n' "$1" "$2"
    return
  fi
  if python3 -c "import sys; v=float(sys.argv[1]); l=float(sys.argv[3]); sys.exit(0 if (v<=l if sys.argv[2]=='le' else v>=l) else 1)" "$2" "$3" "$4"; then
    printf '  ok    %-34s %8.4f (%s %s)\n' "$1" "$2" "$3" "$4"
  else
    printf '  FAIL  %-34s %8.4f (must be %s %s)\n' "$1" "$2" "$3" "$4"
    failures=$((failures + 1))
  fi
}

# floors.txt: scene frames | detect: min recall, max rmse | track: max rmse, max slip, min recall,
# and optionally the minimum fraction of textons re-acquired within 3 frames of coming back from
# occlusion ("-" or absent: none)
while read -r scene frames d_recall d_rmse t_rmse t_slip t_recall t_reacq; do
  dir="$work/$scene"
  "$tools/nrt-synth" --scene "$scene" --frames "$frames" -o "$dir" --quiet
  coupling=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['coupling'])" "$dir/gt.json")
  # The scene's own preset where there is one (as nrt-eval --suite runs it).
  preset=()
  [ -f "$(dirname "$0")/../../presets/$scene.json" ] && preset=(--preset "$scene")
  "$tools/nrt-detect" "$dir/video.mp4" --texton "$(cat "$dir/init.txt")" --coupling "$coupling" \
    "${preset[@]}" -o "$dir/detect.json" --quiet
  "$tools/nrt-eval" "$dir/gt.json" "$dir/detect.json" --frame 0 --gt-visible-min 0.99 --json \
    > "$dir/detect_eval.json"
  "$tools/nrt-track" "$dir/video.mp4" --texton "$(cat "$dir/init.txt")" --coupling "$coupling" \
    "${preset[@]}" -o "$dir/nrt.json" --quiet
  "$tools/nrt-eval" "$dir/gt.json" "$dir/nrt.json" --json > "$dir/nrt_eval.json"
  "$tools/nrt-eval" --baseline lk "$dir/video.mp4" "$dir/gt.json" -o "$dir/lk.json" --json --quiet \
    > "$dir/lk_eval.json"
  echo "$scene ($coupling, $frames frames): nrt rmse $(metric "$dir/nrt_eval.json" rmse)," \
       "lk rmse $(metric "$dir/lk_eval.json" rmse)"
  check "$scene detect recall" "$(metric "$dir/detect_eval.json" recall)" ge "$d_recall"
  check "$scene detect rmse" "$(metric "$dir/detect_eval.json" rmse)" le "$d_rmse"
  check "$scene detect false_vis" "$(metric "$dir/detect_eval.json" false_vis)" le 0
  check "$scene track rmse" "$(metric "$dir/nrt_eval.json" rmse)" le "$t_rmse"
  check "$scene track slip" "$(metric "$dir/nrt_eval.json" slip)" le "$t_slip"
  check "$scene track recall" "$(metric "$dir/nrt_eval.json" recall)" ge "$t_recall"
  if [ -n "${t_reacq:-}" ] && [ "$t_reacq" != "-" ]; then
    reacq=$(metric "$dir/nrt_eval.json" reacquired_3)
    if [ "$reacq" = "None" ]; then
      printf '  FAIL  %-34s (no re-appearance events to score)\n' "$scene track reacquired_3"
      failures=$((failures + 1))
    else
      check "$scene track reacquired_3" "$reacq" ge "$t_reacq"
    fi
  fi
done < "$(dirname "$0")/floors.txt"

# Detection from other starts (issue: the same result, rmse within 0.1 px, when the three points
# move by up to 3 px and when detection starts from a texton at the pattern's edge): each start
# against the scene's own marked texton, on the shots rendered above. On a pattern with no feature
# at its lattice points (the motif), moved clicks move the lattice's phase with them, so those
# are compared up to the phase; under perspective the phase is no plain shift, so only the edges.
starts_check() {  # starts_check SCENE CLICKS_MODE (raw, phase or none)
  local scene=$1 mode=$2 dir="$work/$1" name di dj points base base_phase value
  local preset=()
  [ -f "$(dirname "$0")/../../presets/$scene.json" ] && preset=(--preset "$scene")
  base=$(python3 "$(dirname "$0")/start_check.py" score "$dir/gt.json" "$dir/detect.json" 0 0)
  base_phase=$(python3 "$(dirname "$0")/start_check.py" score "$dir/gt.json" "$dir/detect.json" 0 0 --up-to-phase)
  while read -r name di dj points; do
    local phase_flag=() reference=$base
    if [[ $name == clicks* ]]; then
      [ "$mode" = none ] && continue
      [ "$mode" = phase ] && phase_flag=(--up-to-phase) && reference=$base_phase
    fi
    if ! "$tools/nrt-detect" "$dir/video.mp4" --texton "$points" "${preset[@]}" -o "$dir/start_$name.json" --quiet; then
      printf '  FAIL  %-34s (nrt-detect failed)\n' "$scene detect from $name"
      failures=$((failures + 1))
      continue
    fi
    value=$(python3 "$(dirname "$0")/start_check.py" score "$dir/gt.json" "$dir/start_$name.json" \
              "$di" "$dj" "${phase_flag[@]}")
    check "$scene detect from $name${phase_flag:+ (up to phase)}" "$value" le \
      "$(python3 -c "import sys; print('%.4f' % (float(sys.argv[1]) + 0.1))" "$reference")"
  done < <(python3 "$(dirname "$0")/start_check.py" starts "$dir/gt.json")
}
starts_check cloth raw
starts_check lighting raw
starts_check occluder raw
starts_check fast phase
starts_check perspective none

if [ "$failures" -gt 0 ]; then
  echo "accuracy: $failures check(s) below their floor"
  exit 1
fi
echo "accuracy: all floors held"
