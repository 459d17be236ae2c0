#!/usr/bin/env python3
"""Two builds of `teleop` timed against each other: one whole `teleop ARGS --out DIR`
process of each, alternately, N times, each build with its own DIR in the temp dir (reused
from run to run, as a user's `--out` is); prints each build's best, median and 90th
percentile wall time in ms, and the ratio of the medians.

    deploy/measure/ab.py N OLD_DIR NEW_DIR -- ARGS...      (e.g. -- up --clock sim --quiet)

OLD_DIR and NEW_DIR each hold the four binaries (`teleop`, `teleop-master`, `teleop-slave`,
`teleop-channel-emulator`). Alternating puts a machine whose speed drifts over minutes on
both builds alike."""
import os, statistics, subprocess, sys, tempfile, time

argv = sys.argv[1:]
if "--" not in argv or len(argv[: argv.index("--")]) != 3:
    sys.exit(__doc__)
n, old, new = argv[: argv.index("--")]
args = argv[argv.index("--") + 1:]
walls = {old: [], new: []}
with tempfile.TemporaryDirectory() as tmp:
    for _ in range(int(n)):
        for j, d in enumerate([old, new]):
            out = os.path.join(tmp, f"out{j}")
            t0 = time.perf_counter()
            p = subprocess.run([os.path.join(d, "teleop")] + args + ["--out", out],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
            wall = (time.perf_counter() - t0) * 1e3
            if p.returncode != 0:
                sys.exit(f"{d}/teleop {' '.join(args)} failed:\n{p.stderr[-2000:]}")
            walls[d].append(wall)
for label, d in [("old", old), ("new", new)]:
    v = sorted(walls[d])
    print(f"{label} {d}: best {v[0]:.1f} ms, median {statistics.median(v):.1f} ms, "
          f"p90 {v[int(0.9 * (len(v) - 1))]:.1f} ms ({len(v)} runs)")
print(f"new/old median: {statistics.median(walls[new]) / statistics.median(walls[old]):.3f}")
