#!/usr/bin/env python3
"""A master that plays a recorded teleop log back as its samples: sample k is row k's
q, dq of the given CSV (a `master.csv` of `teleop sim` or `teleop up`), parsed exactly.
Joined as the slave (`teleop up --external slave`), it plays a recorded `slave.csv` the
same way.

    python3 replay_master.py --join OUT/external.json --csv runs/sim/master.csv

The recorded ddq, tau, tau_ext, theta, x, y, fx, fy, e_pc go into this side's log too
(`--state-only`: q and dq alone, the rest NaN). In lockstep, replaying a `teleop sim`
run's master.csv makes teleop's slave write that run's slave.csv byte for byte, and this
side's master.csv is the recorded one byte for byte (over a channel with a delay: the
remote sample used at step 0 is then the start-up prior, as in `teleop sim`).
"""

import sys

import teleop_client as tc
from teleop_client import cli

OWN = {"t", "tr"}  # written by the library (and q, dq, qr, dqr below)


def read_log(path, joints):
    with open(path, encoding="ascii") as f:
        header = f.readline().rstrip("\n").split(",")
        rows = [line.rstrip("\n").split(",") for line in f if line.strip()]
    col = {c: i for i, c in enumerate(header)}
    try:
        qi = [col[f"q{j}"] for j in range(1, joints + 1)]
        dqi = [col[f"dq{j}"] for j in range(1, joints + 1)]
    except KeyError as e:
        raise ValueError(f"{path}: no column {e} in its header") from None
    return header, col, rows, qi, dqi


def main() -> int:
    p = cli.parser(__doc__.split("\n\n")[0])
    p.add_argument("--csv", required=True, help="the recorded log to replay (master.csv; slave.csv for the slave)")
    p.add_argument("--state-only", action="store_true", help="log q and dq only, not the recorded ddq, tau, ... columns")
    args = p.parse_args()

    def make(side):
        header, col, rows, qi, dqi = read_log(args.csv, side.joints)
        if len(rows) < side.steps_planned:
            raise ValueError(f"{args.csv}: {len(rows)} rows, the run has {side.steps_planned} steps")
        skip = OWN | {f"{p}{j}" for p in ("q", "dq", "qr", "dqr") for j in range(1, side.joints + 1)}
        extra = [(c, col[c]) for c in side.columns if c in col and c not in skip] if not args.state_only else []
        q = [[float(r[i]) for i in qi] for r in rows]
        dq = [[float(r[i]) for i in dqi] for r in rows]
        logs = [{c: float(r[i]) for c, i in extra} for r in rows] if extra else None

        def callback(tick: tc.Tick) -> tc.Sample:
            k = tick.k
            return tc.Sample(q[k], dq[k], logs[k] if logs else None)

        return callback

    return cli.run(args, make)


if __name__ == "__main__":
    sys.exit(main())
