#!/usr/bin/env python3
"""Where a lockstep `teleop up --clock sim` spends its wall time: N runs with our debug log
lines on (`RUST_LOG=debug,zenoh=warn`), each event's time in ms after the launcher was
started (this script's clock at the spawn), printed as the median over the runs and each
run's value, in the order of the medians.

    deploy/measure/timeline.py [N] [DIR] [-- EXTRA teleop up ARGS]   (repository root)

DIR holds the four binaries (default target/release). The debug lines cost a little
time of their own; compare timelines with each other, not with `teleop bench`."""
import os, re, statistics, subprocess, sys, tempfile, time

argv = sys.argv[1:]
extra = argv[argv.index("--") + 1:] if "--" in argv else []
argv = argv[: argv.index("--")] if "--" in argv else argv
n = int(argv[0]) if argv else 10
bindir = argv[1] if len(argv) > 1 else "target/release"
LAUNCHER = ["credentials and staging written", "slave started", "every process ended", "combined"]
PROCESS = ["session open", "run started", "the loop ended", "logs written", "report written",
           "session closed"]


def ms_of_day(line):
    m = re.search(r"(\d\d):(\d\d):(\d\d\.\d+)Z", line)
    return (int(m[1]) * 3600 + int(m[2]) * 60 + float(m[3])) * 1e3 if m else None


def events(text, keys, prefix, start, into):
    for line in text.splitlines():
        line = re.sub(r"\x1b\[[0-9;]*m", "", line)
        for k in keys:
            if k in line and ms_of_day(line) is not None:
                into[prefix + k] = ms_of_day(line) - start


rows = []
with tempfile.TemporaryDirectory() as tmp:
    out = os.path.join(tmp, "run")
    env = dict(os.environ, RUST_LOG="debug,zenoh=warn,zenoh_transport=warn")
    for _ in range(n):
        t0 = time.time()
        p = subprocess.run([os.path.join(bindir, "teleop"), "up", "--clock", "sim", "--quiet",
                            "--out", out] + extra, env=env, capture_output=True, text=True)
        end = time.time()
        if p.returncode != 0:
            sys.exit(f"teleop up failed:\n{p.stderr[-2000:]}")
        start = (t0 % 86400) * 1e3
        row = {"launcher exited": (end % 86400) * 1e3 - start}
        events(p.stderr, LAUNCHER, "launcher: ", start, row)
        for who in ["emulator", "master", "slave"]:
            with open(os.path.join(out, "logs", f"{who}.log")) as f:
                events(f.read(), PROCESS, f"{who}: ", start, row)
        rows.append(row)
keys = sorted({k for r in rows for k in r},
              key=lambda k: statistics.median(r[k] for r in rows if k in r))
print(f"{n} runs of teleop up --clock sim {' '.join(extra)}: ms after the launcher's start")
for k in keys:
    v = [r[k] for r in rows if k in r]
    print(f"  {k:36s} median {statistics.median(v):7.1f}   " + " ".join(f"{x:6.1f}" for x in v))
