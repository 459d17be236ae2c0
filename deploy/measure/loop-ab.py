#!/usr/bin/env python3
"""Two builds' lockstep loops timed against each other: one `teleop up --clock sim --quiet
--out DIR [ARGS]` of each, alternately, N times, with our debug log lines on
(`RUST_LOG=debug,zenoh=warn`); for each run the emulator's loop, from its `run started`
line to its `the loop ended` line in `logs/emulator.log`, and the whole process's wall
time. Prints each build's best and median of both, and the ratio of the loop medians.

    deploy/measure/loop-ab.py N OLD_DIR NEW_DIR [-- EXTRA teleop up ARGS]   (repository root)

OLD_DIR and NEW_DIR each hold the four binaries. The loop is the part of the run the
lookahead's rounds take: start-up and the end are left out, so a change to the rounds is
seen without their noise. The debug lines cost a little time of their own."""
import os, re, statistics, subprocess, sys, tempfile, time

argv = sys.argv[1:]
extra = argv[argv.index("--") + 1:] if "--" in argv else []
argv = argv[: argv.index("--")] if "--" in argv else argv
if len(argv) != 3:
    sys.exit(__doc__)
n, old, new = int(argv[0]), argv[1], argv[2]


def ms_of_day(line):
    m = re.search(r"(\d\d):(\d\d):(\d\d\.\d+)Z", line)
    return (int(m[1]) * 3600 + int(m[2]) * 60 + float(m[3])) * 1e3 if m else None


loops = {old: [], new: []}
walls = {old: [], new: []}
env = dict(os.environ, RUST_LOG="debug,zenoh=warn")
with tempfile.TemporaryDirectory() as tmp:
    for _ in range(n):
        for j, d in enumerate([old, new]):
            out = os.path.join(tmp, f"out{j}")
            t0 = time.perf_counter()
            p = subprocess.run([os.path.join(d, "teleop"), "up", "--clock", "sim", "--quiet",
                                "--out", out] + extra,
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                               env=env)
            wall = (time.perf_counter() - t0) * 1e3
            if p.returncode != 0:
                sys.exit(f"{d}/teleop up failed:\n{p.stderr[-2000:]}")
            seen = {}
            with open(os.path.join(out, "logs", "emulator.log")) as f:
                for line in f:
                    line = re.sub(r"\x1b\[[0-9;]*m", "", line)
                    for key in ("run started", "the loop ended"):
                        if key in line:
                            seen[key] = ms_of_day(line)
            if len(seen) != 2 or None in seen.values():
                sys.exit(f"{d}: the emulator's log has no 'run started' and 'the loop ended'")
            loops[d].append(seen["the loop ended"] - seen["run started"])
            walls[d].append(wall)
for label, d in [("old", old), ("new", new)]:
    lo, wa = sorted(loops[d]), sorted(walls[d])
    print(f"{label} {d}: loop best {lo[0]:.1f} ms, median {statistics.median(lo):.1f} ms; "
          f"whole best {wa[0]:.1f} ms, median {statistics.median(wa):.1f} ms ({n} runs)")
print(f"new/old loop median: {statistics.median(loops[new]) / statistics.median(loops[old]):.3f}")
