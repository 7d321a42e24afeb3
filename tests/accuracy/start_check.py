#!/usr/bin/env python3
"""Detection from other starts than the scene's marked texton, for accuracy_check.sh.

  start_check.py starts GT_JSON
      prints one start per line: "NAME DI DJ x0,y0,x1,y1,x2,y2". The textons on the pattern's
      edge in texton (0, 0)'s row and column (fully visible and inside the frame), and texton
      (0, 0) with its three points moved by up to 3 px (three fixed draws).
  start_check.py score GT_JSON DETECT_JSON DI DJ [--up-to-phase]
      prints the vertex rmse of a frame-0 detection whose texton (0, 0) is the GT's (DI, DJ),
      over the GT textons fully visible in frame 0. With --up-to-phase, over the GT textons
      inside the pattern (all eight neighbours in the GT), less the mean vertex offset: on a
      pattern with no feature at its lattice points the clicks set the lattice's phase.
"""
import json
import random
import sys


def textons(path):
    frame = json.load(open(path))["frames"][0]
    return {(t["i"], t["j"]): (t["quad"], t.get("visibility", 1.0)) for t in frame["textons"]}


def starts(gt_path):
    gt = textons(gt_path)
    header = json.load(open(gt_path))
    width, height = header["width"], header["height"]

    def inside(quad):
        return all(0 <= x <= width - 1 and 0 <= y <= height - 1 for x, y in quad)

    full = {k for k, (q, v) in gt.items() if v >= 0.99 and inside(q)}
    points = lambda q: ",".join("%.4f,%.4f" % (x, y) for x, y in q[:3])
    row = sorted(i for i, j in full if j == 0)
    col = sorted(j for i, j in full if i == 0)
    for name, cell in (("left", (row[0], 0)), ("right", (row[-1], 0)),
                       ("top", (0, col[0])), ("bottom", (0, col[-1]))):
        print(name, cell[0], cell[1], points(gt[cell][0]))
    rng = random.Random(1)
    for draw in range(3):
        moved = [(x + rng.uniform(-3, 3), y + rng.uniform(-3, 3)) for x, y in gt[(0, 0)][0][:3]]
        print("clicks%d" % draw, 0, 0, points(moved))


def score(gt_path, detect_path, di, dj, up_to_phase):
    gt = textons(gt_path)
    det = textons(detect_path)
    if up_to_phase:
        kept = {k for k in gt
                if all((k[0] + a, k[1] + b) in gt for a in (-1, 0, 1) for b in (-1, 0, 1))}
    else:
        kept = {k for k, (q, v) in gt.items() if v >= 0.99}
    offsets = []
    for (i, j), (quad, visibility) in det.items():
        cell = (i + di, j + dj)
        if visibility < 0.5 or cell not in kept:
            continue
        for (x, y), (gx, gy) in zip(quad, gt[cell][0]):
            offsets.append((x - gx, y - gy))
    if not offsets:
        print("inf")
        return
    mx = my = 0.0
    if up_to_phase:
        mx = sum(o[0] for o in offsets) / len(offsets)
        my = sum(o[1] for o in offsets) / len(offsets)
    sq = sum((x - mx) ** 2 + (y - my) ** 2 for x, y in offsets) / len(offsets)
    print("%.4f" % sq ** 0.5)


if __name__ == "__main__":
    if sys.argv[1] == "starts":
        starts(sys.argv[2])
    else:
        score(sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5]),
              "--up-to-phase" in sys.argv[6:])
