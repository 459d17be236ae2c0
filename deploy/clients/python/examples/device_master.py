#!/usr/bin/env python3
"""A "device" master: its joint positions come from a stream, as from a haptic device's
driver, rather than from a simulated arm.

    python3 device_master.py --join OUT/external.json --input positions.txt
    my_driver | python3 device_master.py --join OUT/external.json --input -

Each line is `q1 q2`, `t q1 q2`, `q1 q2 dq1 dq2` or `t q1 q2 dq1 dq2` (rad, rad/s, t in s
since the run's start; whitespace or comma separated; blank lines, `#` comments and a
header line are skipped). Each step uses the newest position read so far: from a file,
the newest line whose t is at most the step's time (a file without t: line i at
i / --rate); from stdin, the newest line that has arrived. dq is the line's own when it
gives one, else the finite difference of the two newest positions (over their t, or
their arrival times), and 0 once the stream has ended or has been silent for
--hold-after-s: the position then holds. Before the first line the master sits at the
scenario's master.q0_deg.

The remote (slave) sample in force is in each tick (`tick.remote`): a real driver would
render its force feedback from it; this one only logs it.
"""

import math
import re
import sys
import threading
import time

import teleop_client as tc
from teleop_client import cli

_SPLIT = re.compile(r"[,\s]+")


def parse_line(line: str, joints: int):
    """``(t | None, q, dq | None)`` of one line, or ``None`` for a line to skip."""
    line = line.split("#", 1)[0].strip()
    if not line:
        return None
    try:
        v = [float(x) for x in _SPLIT.split(line) if x]
    except ValueError:
        return None  # a header
    n = joints
    if len(v) == n:
        return None, v, None
    if len(v) == n + 1:
        return v[0], v[1:], None
    if len(v) == 2 * n:
        return None, v[:n], v[n:]
    if len(v) == 2 * n + 1:
        return v[0], v[1 : n + 1], v[n + 1 :]
    raise ValueError(f"a line of {len(v)} values; expected {n}, {n + 1}, {2 * n} or {2 * n + 1}: {line!r}")


class FileStream:
    """Every line of a file, each available from its time on."""

    def __init__(self, path: str, joints: int, rate_hz: float):
        self.readings = []  # (t, q, dq|None)
        with open(path, encoding="utf-8") as f:
            for i, line in enumerate(f):
                r = parse_line(line, joints)
                if r is None:
                    continue
                t, q, dq = r
                if t is None:
                    t = len(self.readings) / rate_hz
                if self.readings and t < self.readings[-1][0]:
                    raise ValueError(f"{path}:{i + 1}: t = {t} goes back in time")
                self.readings.append((t, q, dq))
        if not self.readings:
            raise ValueError(f"{path}: no positions in it")
        self.i = -1

    def at(self, t_s: float):
        """The two newest readings available at ``t_s`` and whether more are to come."""
        r = self.readings
        while self.i + 1 < len(r) and r[self.i + 1][0] <= t_s + 1e-12:
            self.i += 1
        newest = r[self.i] if self.i >= 0 else None
        previous = r[self.i - 1] if self.i >= 1 else None
        return newest, previous, self.i + 1 < len(r)


class StdinStream:
    """Lines read from a pipe on a thread of their own; the newest wins."""

    def __init__(self, source, joints: int):
        self.lock = threading.Lock()
        self.newest = self.previous = None
        self.ended = False
        self.error = None
        self.t0 = time.monotonic()
        threading.Thread(target=self._read, args=(source, joints), daemon=True, name="device-reader").start()

    def _read(self, source, joints):
        try:
            for line in source:
                r = parse_line(line, joints)
                if r is None:
                    continue
                t, q, dq = r
                arrived = time.monotonic() - self.t0
                with self.lock:
                    self.previous, self.newest = self.newest, (arrived if t is None else t, q, dq, arrived)
        except Exception as e:  # a malformed line: the stream ends, the run is told
            self.error = e
        finally:
            with self.lock:
                self.ended = True

    def at(self, t_s: float):
        with self.lock:
            return self.newest, self.previous, not self.ended


class DeviceMaster:
    def __init__(self, side: tc.Side, stream, hold_after_s: float):
        m = side.scenario.section("master")
        q0 = m.get("q0_deg") or [0.0] * side.joints
        self.q0 = [math.radians(v) for v in q0]
        self.stream, self.hold_after_s = stream, hold_after_s
        self.joints = side.joints
        self.live_stdin = isinstance(stream, StdinStream)

    def __call__(self, tick: tc.Tick) -> tc.Sample:
        newest, previous, more = self.stream.at(tick.t_s)
        if getattr(self.stream, "error", None) is not None:
            raise ValueError(f"the position stream: {self.stream.error}")
        if newest is None:
            return tc.Sample(self.q0, [0.0] * self.joints)
        t, q, dq = newest[0], newest[1], newest[2]
        if self.live_stdin:
            age = (time.monotonic() - self.stream.t0) - newest[3]
        else:
            age = tick.t_s - t
        # Held (dq = 0) once the stream has ended and its last position is past, or when it
        # has been silent too long.
        held = (not more and age > 1e-9) or age > self.hold_after_s
        if dq is None:
            if held or previous is None or t <= previous[0]:
                dq = [0.0] * self.joints
            else:
                span = t - previous[0]
                dq = [(a - b) / span for a, b in zip(q, previous[1])]
        elif held:
            dq = [0.0] * self.joints
        return tc.Sample(q, dq)


def main() -> int:
    p = cli.parser(__doc__.split("\n\n")[0])
    p.add_argument("--input", required=True, help="the position stream: a file, or - for stdin")
    p.add_argument("--rate", type=float, help="a file without t: lines per second (default: one per step)")
    p.add_argument("--hold-after-s", type=float, default=0.05, help="dq = 0 once the newest position is this old (default 0.05 s)")
    args = p.parse_args()

    def make(side):
        if side.role != "master":
            raise tc.TeleopError(f"the join file is for the {side.role}; this example plays the master")
        if args.input == "-":
            stream = StdinStream(sys.stdin, side.joints)
        else:
            stream = FileStream(args.input, side.joints, args.rate or 1.0 / side.dt_s)
        return DeviceMaster(side, stream, args.hold_after_s)

    return cli.run(args, make)


if __name__ == "__main__":
    sys.exit(main())
