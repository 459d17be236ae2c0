"""What the examples share: ``--join``, running a side, and the exit status (0 for a
complete run; non-zero with one line on stderr otherwise)."""

from __future__ import annotations

import argparse
import sys

from .side import RunError, TeleopError, join_file


def parser(description: str) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--join", required=True, metavar="PATH", help="the join file (`teleop up --external ROLE` writes OUT/external.json)")
    p.add_argument("--start-timeout-s", type=float, default=30.0, help="wait this long for the run to start (default 30)")
    p.add_argument("--stall-timeout-s", type=float, default=10.0, help="lockstep: give up after this long without a step order (default 10)")
    p.add_argument("--quiet", action="store_true", help="no progress lines on stderr")
    p.add_argument("--normal-priority", action="store_true", help="realtime: do not try SCHED_FIFO for the loop")
    return p


def complete(report: dict) -> str | None:
    """Why the run in ``report`` is not complete, or ``None``."""
    if report.get("ended_early"):
        return str(report["ended_early"])
    if report.get("interrupted"):
        return f"interrupted at step {report['steps']} of {report['steps_planned']}"
    if report.get("steps") != report.get("steps_planned"):
        return f"ran {report['steps']} of {report['steps_planned']} steps"
    return None


def run(args, make_callback) -> int:
    """Joins with ``args.join``, builds the callback with ``make_callback(side)``, runs,
    and returns the exit status."""
    name = sys.argv[0].rsplit("/", 1)[-1]
    try:
        side = join_file(
            args.join,
            start_timeout_s=args.start_timeout_s,
            stall_timeout_s=args.stall_timeout_s,
            quiet=args.quiet,
            realtime_priority=not args.normal_priority,
        )
        callback = make_callback(side)
        report = side.run(callback)
    except RunError as e:
        print(f"{name}: {e}", file=sys.stderr)
        return 1
    except (TeleopError, OSError, ValueError, KeyError) as e:
        print(f"{name}: {e}", file=sys.stderr)
        return 2
    why = complete(report)
    if why is not None:
        print(f"{name}: incomplete run: {why}", file=sys.stderr)
        return 130 if report.get("interrupted") else 1
    if not args.quiet:
        print(f"{name}: {report['steps']} steps, {report['clock']}, wrote {side.out}/{side.role}.csv and .json", file=sys.stderr)
    return 0
