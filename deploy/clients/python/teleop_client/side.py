"""One side (master or slave) of a teleop run, played by this Python process.

The protocol is docs/distributed.md ("Life cycle and safe behaviour", "Key expressions",
"Clocks") over the bytes of docs/wire-format.md:

1. open a Zenoh session (the run's JSON5 configuration as it is, or an insecure one that
   matches teleop's ``--insecure`` transport); declare the inbox and control
   subscriptions, the liveliness follower, the ``run/<role>`` queryable, the state
   publisher, and last the liveliness token ``alive/<role>`` (docs/external.md);
2. wait for the emulator's ``RunInfo`` on ``control`` with our fingerprint and clock
   (others are counted in ``link.control_ignored``), then for the emulator's subscription
   on our state key;
3. run ``steps`` steps: in real time on our own clock (step k at epoch + k·dt), in
   lockstep as the emulator's ``Steps`` orders say;
4. write ``<out>/<role>.csv`` (streamed) and ``<out>/<role>.json`` (atomically), whatever
   happened.

The callback is called once per step k with a :class:`Tick` and returns the
:class:`Sample` of step k (published with seq k, t_s = k·dt, and row k of the log). It
sees the remote sample in force at step k, after that step's bounds and deliveries. In
lockstep that means sample k goes out once tick k has run (sample 0 before any order, as
the emulator needs it to begin): each ``States`` answer carries the samples of the ticks
just run, where teleop's own side, whose sample k+1 is its state after step k, sends the
ticks' next samples. The emulator takes either in order; the logs are teleop sim's.
"""

from __future__ import annotations

import gc
import json
import math
import os
import queue
import re
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from typing import Callable

from . import wire
from .log import CsvLog, write_json_atomic
from .safe import SafeRule
from .scenario import Scenario, ScenarioError, load as load_scenario

#: How far ahead of the receiver's clock a sample may be stamped, s (teleop_common::admit).
FUTURE_TOLERANCE_S = 0.05
#: Lockstep: resend what the emulator has not taken after this long without progress.
LOCKSTEP_RESEND_S = 0.1
#: Receive queue of a lockstep side, messages (teleop's QUEUE_CAPACITY).
QUEUE_CAPACITY = 8192
#: Realtime: bounds taken per tick at most, and bounds held between ticks.
BOUNDS_PER_TICK, BOUNDS_KEPT = 4, 16
#: Realtime: sleep until this long before a deadline, then spin (releasing the GIL).
SPIN_NS = 200_000
#: Realtime: the loop thread's SCHED_FIFO priority when allowed (teleop's LOOP_PRIORITY).
LOOP_PRIORITY = 50

_RUN_ID = re.compile(r"^[A-Za-z0-9._-]+$")
ROLES = ("master", "slave")


class TeleopError(Exception):
    """A side that cannot join (bad arguments, a join file or scenario at odds)."""


class RunError(TeleopError):
    """The run ended early (start timeout, stall, emulator gone, a failed stop, the
    callback raised). Both files were written; ``report`` is what ``<role>.json`` holds."""

    def __init__(self, message: str, report: dict | None = None):
        super().__init__(message)
        self.report = report


class Sample:
    """A side's state at one step: ``q``, ``dq`` (one value per joint), and ``log``, extra
    log columns by name (``tau1``, ``ddq1``, ``x``, ...). A remote sample (``Tick.remote``)
    also has its sender's ``seq`` and ``t_s``; ``prior`` is true for the start-up prior
    (the peer's initial state from the scenario, in force before its first sample when
    ``before_first_sample = "initial_state"``, teleop's default)."""

    __slots__ = ("q", "dq", "log", "seq", "t_s", "prior")

    def __init__(
        self,
        q,
        dq,
        log: dict | None = None,
        seq: int | None = None,
        t_s: float | None = None,
        prior: bool = False,
    ):
        self.q = list(q)
        self.dq = list(dq)
        self.log = log
        self.seq = seq
        self.t_s = t_s
        self.prior = prior

    def __repr__(self) -> str:
        extra = f", seq={self.seq}, t_s={self.t_s}" if self.seq is not None else ""
        if self.prior:
            extra += ", prior=True"
        return f"Sample(q={self.q}, dq={self.dq}{extra})"


@dataclass(frozen=True, slots=True)
class Tick:
    """Step ``k`` at ``t_s`` = k·dt, with the remote sample in force and its age
    t_s − remote.t_s. ``remote`` is ``None`` while the safe behaviour holds and, with
    ``before_first_sample = "hold"``, before the first remote sample; with
    ``"initial_state"`` (the default) the peer's initial state is in force until then
    (``remote.prior`` true), as in teleop's own sides."""

    k: int
    t_s: float
    remote: Sample | None
    remote_age_s: float | None
    dt_s: float
    steps: int


# ----------------------------------------------------------------------- receive rules

ACCEPTED, STALE, NON_FINITE, INCONSISTENT, FROM_THE_FUTURE, WRONG_LAYOUT = (
    "accepted",
    "stale",
    "non_finite",
    "inconsistent",
    "from_the_future",
    "wrong_layout",
)


def judge(s: wire.WireSample, joints: int, dt_s: float, now_s: float, newest: int | None) -> str:
    """teleop's receive rule (``Reception::judge``) for a layout-0 side."""
    if s.layout != 0 or s.joints != joints or len(s.dq) != joints:
        return WRONG_LAYOUT
    if not s.is_finite():
        return NON_FINITE
    seq_time = float(s.seq) * dt_s
    if abs(seq_time - s.t_s) > dt_s / 2.0:
        return INCONSISTENT
    limit = now_s + FUTURE_TOLERANCE_S
    if s.t_s > limit or seq_time > limit:
        return FROM_THE_FUTURE
    if newest is not None and s.seq <= newest:
        return STALE
    return ACCEPTED


def _rx() -> dict:
    return {
        "accepted": 0,
        "stale": 0,
        "non_finite": 0,
        "undecodable": 0,
        "inconsistent": 0,
        "from_the_future": 0,
        "superseded": 0,
        "wrong_layout": 0,
    }


class _Inlet:
    """Realtime inbox: judged in the Zenoh callback, the newest admitted sample kept in
    one slot (a valid sample replaced before the loop took it: ``superseded``)."""

    def __init__(self, dt_s: float, joints: int):
        self.dt_s, self.joints = dt_s, joints
        self.lock = threading.Lock()
        self.epoch_ns: int | None = None
        self.newest: int | None = None
        self.slot: tuple | None = None
        self.bounds: deque = deque(maxlen=BOUNDS_KEPT)
        self.rx = _rx()
        self.wrong_kind = 0
        self.before_start = 0

    def offer(self, payload: bytes, at_ns: int) -> None:
        try:
            m = wire.decode(payload)
        except wire.NonFinite:
            with self.lock:
                self.rx["non_finite"] += 1
            return
        except wire.CodecError:
            with self.lock:
                self.rx["undecodable"] += 1
            return
        with self.lock:
            if isinstance(m, wire.WireSample):
                self._admit(m, at_ns)
            elif isinstance(m, wire.States):
                for s in m.samples:
                    self._admit(s, at_ns)
            elif isinstance(m, wire.Bound):
                self.bounds.append(m)
            else:
                self.wrong_kind += 1

    def _admit(self, s: wire.WireSample, at_ns: int) -> None:
        if s.layout != 0 or s.joints != self.joints:
            self.rx["wrong_layout"] += 1
            return
        if self.epoch_ns is None:
            self.before_start += 1
            return
        now_s = max(at_ns - self.epoch_ns, 0) / 1e9
        v = judge(s, self.joints, self.dt_s, now_s, self.newest)
        if v != ACCEPTED:
            self.rx[v] += 1
            return
        self.newest = s.seq
        if self.slot is not None:
            self.rx["superseded"] += 1
        self.slot = (s, at_ns)
        self.rx["accepted"] += 1

    def take(self):
        with self.lock:
            a, self.slot = self.slot, None
            return a

    def take_bound(self):
        with self.lock:
            return self.bounds.popleft() if self.bounds else None


class _Control:
    """The control key, judged in its callback: our start, a stop for this run."""

    def __init__(self, fingerprint: int, clock: int, inlet: _Inlet | None):
        self.fingerprint, self.clock, self.inlet = fingerprint, clock, inlet
        self.lock = threading.Lock()
        self.start: wire.RunInfo | None = None
        self.foreign: wire.RunInfo | None = None
        self.stop: int | None = None
        self.ignored = 0
        self.undecodable = 0
        self.non_finite = 0
        self.started = threading.Event()

    def offer(self, payload: bytes) -> None:
        try:
            m = wire.decode(payload)
        except wire.NonFinite:
            with self.lock:
                self.non_finite += 1
            return
        except wire.CodecError:
            with self.lock:
                self.undecodable += 1
            return
        with self.lock:
            if isinstance(m, wire.RunInfo):
                if m.fingerprint == self.fingerprint and m.clock == self.clock:
                    if self.start is None:
                        self.start = m
                        if self.inlet is not None:
                            with self.inlet.lock:
                                self.inlet.epoch_ns = max(m.epoch_unix_ns, 1)
                        self.started.set()
                    elif self.start.epoch_unix_ns != m.epoch_unix_ns:
                        self.ignored += 1  # another emulator's start for the same scenario
                else:
                    if self.foreign is None:
                        self.foreign = m
                    self.ignored += 1
            elif isinstance(m, wire.Stop) and self._stop_is_for(m):
                if self.stop is None:
                    self.stop = m.reason
                self.started.set()
            else:
                self.ignored += 1

    def _stop_is_for(self, s: wire.Stop) -> bool:
        # Our scenario and, once started, our epoch (teleop_common::admit::stop_is_for).
        if s.fingerprint != self.fingerprint:
            return False
        return self.start is None or s.epoch_unix_ns == self.start.epoch_unix_ns


class _Intake:
    """A side's end of the emulator's ``Steps`` packing (``teleop_common::lookahead::Intake``)."""

    def __init__(self):
        self.next_order = 0
        self.bounds: list = []
        self.deliveries: list = []

    def take(self, m: wire.Steps, next_tick: int):
        """``("run", [(k, bound|None, [deliveries])])``, or ``"copy"``/``"gap"``/``"wrong_tick"``."""
        if m.order < self.next_order:
            return "copy"
        if m.order > self.next_order:
            return "gap"
        if m.seq != next_tick:
            return "wrong_tick"
        self.next_order += 1
        self.bounds.extend(m.bounds)
        self.deliveries.extend(m.deliveries)
        if m.ticks == 0:
            return ("run", [])
        out = [[k, None, []] for k in range(m.seq, m.seq + m.ticks)]
        for k, b in self.bounds:
            out[k - m.seq][1] = b
        for k, d in self.deliveries:
            out[k - m.seq][2].append(d)
        self.bounds.clear()
        self.deliveries.clear()
        return ("run", out)


def _quantiles(values: list[float]) -> dict:
    """count, mean, min, p50, p99, max (nearest rank) of ``values``."""
    n = len(values)
    if n == 0:
        return {"count": 0, "mean": 0.0, "min": 0.0, "p50": 0.0, "p99": 0.0, "max": 0.0}
    v = sorted(values)

    def rank(p: float) -> float:
        return v[max(math.ceil(p / 100.0 * n) - 1, 0)]

    return {"count": n, "mean": math.fsum(v) / n, "min": v[0], "p50": rank(50), "p99": rank(99), "max": v[-1]}


# ----------------------------------------------------------------------------- Zenoh


def insecure_config(connect: str):
    """The configuration of teleop's ``--insecure`` sides (common/shell/src/session.rs):
    peer mode, no multicast scouting, gossip connecting to nobody, Zenoh's stock
    transport with 16 batches for the real-time priority, fast reconnects, and the
    emulator's endpoint."""
    import zenoh

    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("scouting/gossip/autoconnect", "[]")
    c.insert_json5("transport/link/tx/queue/size/real_time", "16")
    c.insert_json5("connect/retry", "{ period_init_ms: 5, period_max_ms: 500, period_increase_factor: 2 }")
    c.insert_json5("listen/endpoints", "[]")
    c.insert_json5("connect/endpoints", json.dumps([connect]))
    return c


def _open_session(config, limit_s: float, interrupted: Callable[[], bool]):
    """``zenoh.open`` on a thread of its own, tried again until ``limit_s`` (a client
    whose router is not up yet fails at once; a peer keeps trying by itself)."""
    import zenoh

    t0 = time.monotonic()
    last_error = "nothing answered"
    while True:
        box: dict = {}

        def attempt():
            try:
                box["s"] = zenoh.open(config)
            except Exception as e:  # zenoh.ZError and friends
                box["e"] = e

        th = threading.Thread(target=attempt, name="zenoh-open", daemon=True)
        th.start()
        while th.is_alive():
            th.join(0.02)
            if interrupted():
                raise KeyboardInterrupt
            if time.monotonic() - t0 > limit_s:
                raise TeleopError(f"could not open the Zenoh session within {limit_s:g} s: {last_error}")
        if "s" in box:
            return box["s"]
        last_error = str(box.get("e"))
        if time.monotonic() - t0 > limit_s:
            raise TeleopError(f"opening the Zenoh session: {last_error}")
        time.sleep(0.25)


# ------------------------------------------------------------------------------- Side


class Side:
    """One side of a run, ready to :meth:`run`. Made by :func:`join` or :func:`join_file`."""

    def __init__(
        self,
        *,
        role: str,
        run_id: str,
        clock: str,
        scenario: Scenario,
        out: str,
        zenoh_config: str | None,
        connect: str | None,
        columns: list[str],
        joints: int,
        start_timeout_s: float = 30.0,
        stall_timeout_s: float = 10.0,
        quiet: bool = False,
        realtime_priority: bool = True,
    ):
        self.role, self.run_id, self.clock = role, run_id, clock
        self.realtime_priority = realtime_priority
        self.scenario = scenario
        self.out = os.path.abspath(out)
        self.zenoh_config, self.connect = zenoh_config, connect
        self.columns, self.joints = list(columns), joints
        self.start_timeout_s, self.stall_timeout_s = start_timeout_s, stall_timeout_s
        self.quiet = quiet
        self.steps_planned = scenario.steps
        self.dt_s = scenario.dt_s
        self.dt_ns = scenario.dt_ns
        self.fingerprint = scenario.fingerprint
        self.clock_code = wire.CLOCK_CODES[clock]
        self.peer = "slave" if role == "master" else "master"
        self._reset()

    def _reset(self):
        self._interrupt = False
        self.rx = _rx()
        self.link = {"wrong_kind": 0, "unexpected_steps": 0, "queue_overflow": 0, "resent": 0, "control_ignored": 0}
        self.k = 0  # steps run
        self.epoch_ns = 0
        self.interrupted = False
        self.diverged_at_s: float | None = None
        self.e2e_ns: list[int] = []
        self.periods_ms: list[float] = []
        self.late_steps = 0
        self.max_lateness_ms = 0.0
        self.wall_s = 0.0
        self.remote: Sample | None = self._prior()
        self.newest_seq: int | None = None
        self.safe = SafeRule(self.scenario.safe_enabled, self.scenario.safe_margin_s)

    def _prior(self) -> Sample | None:
        """The start-up prior (``Side::with_model``): the peer's initial state, seq 0,
        t_s 0, with ``before_first_sample = "initial_state"``."""
        raw = self.scenario.raw
        if raw.get("before_first_sample", "initial_state") != "initial_state":
            return None
        peer = raw.get(self.peer, {})
        q0, dq0 = peer.get("q0_deg", []), peer.get("dq0_deg_s", [])
        joint = lambda v, i: float(v[i]) if i < len(v) else 0.0
        q = [math.radians(joint(q0, i)) for i in range(self.joints)]
        dq = [math.radians(joint(dq0, i)) for i in range(self.joints)]
        return Sample(q, dq, None, 0, 0.0, prior=True)

    def key(self, rest: str) -> str:
        return f"teleop/{self.run_id}/{rest}"

    def _say(self, msg: str) -> None:
        if not self.quiet:
            print(f"teleop-client {self.role}: {msg}", file=sys.stderr, flush=True)

    # ------------------------------------------------------------------ public

    def run(self, callback: Callable[[Tick], Sample]) -> dict:
        """Plays this side until the run ends; returns the report written to
        ``<out>/<role>.json``. Raises :class:`RunError` (after writing both files) when the
        run ended early; an interrupted run (SIGINT, SIGTERM, the emulator's stop)
        returns its report with ``interrupted: true``."""
        self._reset()
        os.makedirs(self.out, exist_ok=True)
        old = self._install_signals()
        self._log = CsvLog(os.path.join(self.out, f"{self.role}.csv"), self.columns, self.joints)
        error: BaseException | None = None
        ended_early: str | None = None
        session = None
        try:
            session = self._open()
            self._declare(session)
            if self._wait_for_start():
                self._wait_for_matching()
                t0 = time.monotonic()
                try:
                    if self.clock == "sim":
                        self._lockstep(callback)
                    else:
                        self._realtime(callback)
                finally:
                    self.wall_s = time.monotonic() - t0
        except KeyboardInterrupt:
            self.interrupted = True
        except RunError as e:
            error, ended_early = e, str(e)
        except TeleopError as e:
            error, ended_early = e, str(e)
        except Exception as e:  # the callback, or an I/O error
            error, ended_early = e, f"{type(e).__name__}: {e}"
        finally:
            self._restore_signals(old)
        report = self._finish(ended_early)
        self._close(session)
        if error is not None:
            raise RunError(ended_early or str(error), report) from error
        return report

    # ------------------------------------------------------------------ signals

    def _install_signals(self):
        if threading.current_thread() is not threading.main_thread():
            return None

        def on_signal(signum, frame):
            self._interrupt = True

        old = {}
        for s in (signal.SIGINT, signal.SIGTERM):
            old[s] = signal.signal(s, on_signal)
        return old

    @staticmethod
    def _restore_signals(old):
        if old:
            for s, h in old.items():
                signal.signal(s, h)

    # ------------------------------------------------------------------ session

    def _open(self):
        import zenoh

        if self.zenoh_config is not None:
            try:
                config = zenoh.Config.from_file(self.zenoh_config)
            except Exception as e:
                raise TeleopError(f"reading the Zenoh configuration {self.zenoh_config}: {e}") from e
        else:
            self._say("insecure: no authentication, no access control")
            config = insecure_config(self.connect)
        return _open_session(config, self.start_timeout_s, lambda: self._interrupt)

    def _declare(self, session) -> None:
        import zenoh

        sim = self.clock == "sim"
        self._events: queue.Queue = queue.Queue(QUEUE_CAPACITY)
        self._inlet = None if sim else _Inlet(self.dt_s, self.joints)
        self._control = _Control(self.fingerprint, self.clock_code, self._inlet)
        self._present: set = set()
        subs = []
        # Subscriptions and the queryable first, the token last (docs/distributed.md).
        if sim:
            ev = self._events

            def on_inbox(sample):
                try:
                    ev.put_nowait(("data", sample.payload.to_bytes()))
                except queue.Full:
                    self.link["queue_overflow"] += 1

        else:
            inlet = self._inlet

            def on_inbox(sample):
                inlet.offer(sample.payload.to_bytes(), time.time_ns())

        subs.append(session.declare_subscriber(self.key(f"inbox/{self.role}"), on_inbox))
        control = self._control
        subs.append(session.declare_subscriber(self.key("control"), lambda s: control.offer(s.payload.to_bytes())))
        prefix = self.key("alive/")

        def on_presence(sample):
            who = str(sample.key_expr)[len(prefix) :]
            alive = sample.kind == zenoh.SampleKind.PUT
            if alive:
                self._present.add(who)
            else:
                self._present.discard(who)
            if sim:
                try:
                    self._events.put_nowait(("presence", who, alive))
                except queue.Full:
                    self.link["queue_overflow"] += 1
            elif not alive:
                self._say(f"{who} left (t = {self._now_s():.3f} s)")

        subs.append(session.liveliness().declare_subscriber(self.key("alive/*"), on_presence, history=True))
        run_key = self.key(f"run/{self.role}")

        def on_query(q):
            info = wire.RunInfo(
                seq=self.k,
                t_s=0.0,
                epoch_unix_ns=self.epoch_ns,
                fingerprint=self.fingerprint,
                steps=self.steps_planned,
                dt_ns=self.dt_ns,
                clock=self.clock_code,
            )
            try:
                q.reply(run_key, wire.encode_run_info(info))
            except Exception as e:
                self._say(f"cannot answer a run query: {e}")

        self._queryable = session.declare_queryable(run_key, on_query)
        if sim:
            self._pub = session.declare_publisher(
                self.key(f"state/{self.role}"),
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=True,
            )
        else:
            self._pub = session.declare_publisher(
                self.key(f"state/{self.role}"),
                congestion_control=zenoh.CongestionControl.DROP,
                priority=zenoh.Priority.REAL_TIME,
                express=False,
            )
        self._subs = subs
        self._token = session.liveliness().declare_token(self.key(f"alive/{self.role}"))
        self._say(f"run {self.run_id}, clock {self.clock}, fingerprint {self.fingerprint:016x}: waiting for the emulator")

    def _close(self, session) -> None:
        if session is None:
            return
        try:
            session.close()
        except Exception:
            pass

    def _now_s(self) -> float:
        return (time.time_ns() - self.epoch_ns) / 1e9 if self.epoch_ns else 0.0

    # ------------------------------------------------------------------ start

    def _wait_for_start(self) -> bool:
        deadline = time.monotonic() + self.start_timeout_s
        c = self._control
        while True:
            if self._interrupt:
                self.interrupted = True
                return False
            with c.lock:
                stop, start = c.stop, c.start
            if stop is not None:
                self._stopped(stop)
                return False
            if start is not None:
                self.epoch_ns = start.epoch_unix_ns
                self._say(f"run started (epoch {start.epoch_unix_ns})")
                return True
            left = deadline - time.monotonic()
            if left <= 0:
                run = self.run_id
                if c.foreign is not None:
                    f = c.foreign
                    raise RunError(
                        f"within {self.start_timeout_s:g} s the only start messages of run {run} were for another run "
                        f"(scenario fingerprint {f.fingerprint:016x}, clock {wire.CLOCK_NAMES[f.clock]}; {self.role} runs "
                        f"{self.fingerprint:016x}, clock {self.clock}): the scenario must be the run's normalised scenario.toml "
                        "and the clock the emulator's"
                    )
                if "emulator" in self._present:
                    raise RunError(
                        f"the emulator of run {run} is there but did not start the run within {self.start_timeout_s:g} s: "
                        f"is the {self.peer} running with run id {run}?"
                    )
                raise RunError(
                    f"no emulator for run {run} within {self.start_timeout_s:g} s: start teleop-channel-emulator with "
                    f"--run-id {run} and check the endpoint"
                )
            c.started.wait(min(left, 0.05))

    def _stopped(self, reason: int) -> None:
        if reason == wire.STOP_INTERRUPTED:
            self._say("the emulator stopped the run (interrupted)")
            self.interrupted = True
            return
        if reason == wire.STOP_FAILED:
            if not self.epoch_ns:
                raise RunError(
                    "the emulator refused the run before its start (its log says why): typically this side's "
                    f"fingerprint {self.fingerprint:016x} or clock {self.clock} is not the emulator's; the scenario "
                    "must be the run's normalised scenario.toml"
                )
            raise RunError("the emulator stopped the run: it failed; its log says why")
        raise RunError(f"the emulator stopped the run: reason code {reason}")

    def _wait_for_matching(self) -> None:
        deadline = time.monotonic() + 5.0
        while not self._pub.matching_status:
            if time.monotonic() > deadline:
                raise RunError("the emulator started the run but its subscription never arrived")
            if self._interrupt:
                raise KeyboardInterrupt
            time.sleep(0.0002)

    # ------------------------------------------------------------------ a step

    def _receive(self, s: wire.WireSample, now_s: float) -> str:
        """``Side::receive_at``: judge, count, keep a newer valid sample (in the safe
        behaviour only if fresh enough to end it)."""
        v = judge(s, self.joints, self.dt_s, now_s, self.newest_seq)
        self.rx[v] += 1
        if v == ACCEPTED:
            self.newest_seq = s.seq
            if self.safe.fresh(now_s, s.t_s):
                self.remote = Sample(s.q, s.dq, None, s.seq, s.t_s)
        return v

    def _call(self, callback, k: int, t: float) -> Sample:
        """The callback's sample of step ``k`` (checked), with the remote sample in force;
        counts step ``k`` as run. The caller publishes it and logs its row."""
        r = self.remote
        tick = Tick(k, t, r, None if r is None else t - r.t_s, self.dt_s, self.steps_planned)
        out = callback(tick)
        if not isinstance(out, Sample):
            if isinstance(out, (tuple, list)) and len(out) in (2, 3):
                out = Sample(*out)
            else:
                raise TypeError(f"the callback returned {type(out).__name__}, not a teleop_client.Sample")
        if len(out.q) != self.joints or len(out.dq) != self.joints:
            raise ValueError(
                f"step {k}: the callback's sample has {len(out.q)} q and {len(out.dq)} dq, the arm {self.joints} joints"
            )
        q = [float(v) for v in out.q]
        dq = [float(v) for v in out.dq]
        if self.diverged_at_s is None and not all(math.isfinite(v) for v in q + dq):
            self.diverged_at_s = t
        self.k = k + 1
        return Sample(q, dq, out.log, k, t), r

    # ------------------------------------------------------------------ lockstep

    def _publish_states(self, samples: list, orders: int) -> None:
        per = wire.max_samples(0, self.joints)
        for i in range(0, len(samples), per):
            chunk = samples[i : i + per]
            b = wire.encode_states(chunk[0][0], orders, chunk, self.joints)
            self._pub.put(b)

    def _lockstep(self, callback) -> None:
        steps, dt = self.steps_planned, self.dt_s
        intake = _Intake()
        # Sample 0 before any step order: it is what sets the emulator going. Its row waits
        # for tick 0 (the log has one row per step run).
        first, first_used = self._call(callback, 0, 0.0)
        self.k = 0
        last_sample = first
        unacked = [(0, 0.0, first.q, first.dq)]
        self._publish_states(unacked, 0)
        last = resent_at = time.monotonic()
        events = self._events
        while self.k < steps:
            if self._interrupt:
                self.interrupted = True
                return
            with self._control.lock:
                stop = self._control.stop
            if stop is not None:
                self._stopped(stop)
                return
            try:
                ev = events.get(timeout=0.05)
            except queue.Empty:
                idle = time.monotonic() - last
                if idle > self.stall_timeout_s:
                    raise RunError(
                        f"no step order for {self.stall_timeout_s:g} s at step {self.k}: the emulator is gone or stalled"
                    )
                if idle > LOCKSTEP_RESEND_S and time.monotonic() - resent_at > LOCKSTEP_RESEND_S:
                    self._publish_states(unacked, intake.next_order)
                    self.link["resent"] += 1
                    resent_at = time.monotonic()
                continue
            if ev[0] == "presence":
                if ev[1] == "emulator" and not ev[2]:
                    raise RunError(f"the emulator left at step {self.k}")
                continue
            try:
                m = wire.decode(ev[1])
            except wire.NonFinite:
                self.rx["non_finite"] += 1
                continue
            except wire.CodecError:
                self.rx["undecodable"] += 1
                continue
            if not isinstance(m, wire.Steps):
                self.link["wrong_kind"] += 1
                continue
            taken = intake.take(m, self.k)
            if not isinstance(taken, tuple):
                self.link["unexpected_steps"] += 1
                continue
            ticks = taken[1]
            unacked = [s for s in unacked if s[0] >= m.received]
            fresh = len(unacked)
            for k, bound, deliveries in ticks:
                t = k * dt
                if bound is not None:
                    self.safe.set_bound(t, bound)
                for d in deliveries:
                    self._receive(d, t)
                if self.safe.check(t, None if self.remote is None else self.remote.t_s):
                    self.remote = None
                if k == 0:
                    # Sample 0 went out before tick 0's order: its row now, as it was made.
                    self._log.row(0.0, first.q, first.dq, first_used, first.log)
                    self.k = 1
                else:
                    s, used = self._call(callback, k, t)
                    self._log.row(t, s.q, s.dq, used, s.log)
                    unacked.append((k, t, s.q, s.dq))
                    last_sample = s
                if self.k == steps:
                    # The confirmation the emulator waits for: sample `steps`, in no log.
                    unacked.append((steps, steps * dt, last_sample.q, last_sample.dq))
            if not ticks:
                continue
            self._publish_states(unacked[fresh:], intake.next_order)
            last = time.monotonic()

    # ------------------------------------------------------------------ realtime

    def _realtime(self, callback) -> None:
        # The loop runs on this thread: SCHED_FIFO when allowed (as teleop's loops; a
        # compile on the same cores otherwise delays it by milliseconds), and no cyclic
        # garbage collection during the run (its pauses would be late steps).
        policy = self._try_fifo()
        gc_was = gc.isenabled()
        gc.collect()
        gc.disable()
        try:
            self._realtime_loop(callback)
        finally:
            if gc_was:
                gc.enable()
            if policy is not None:
                try:
                    os.sched_setscheduler(0, policy[0], os.sched_param(policy[1]))
                except OSError:
                    pass

    def _try_fifo(self):
        if not self.realtime_priority or not hasattr(os, "sched_setscheduler"):
            return None
        try:
            old = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
            os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(LOOP_PRIORITY))
            self._say("control loop on SCHED_FIFO")
            return old
        except (OSError, AttributeError) as e:
            self._say(f"control loop at normal priority ({e})")
            return None

    def _realtime_loop(self, callback) -> None:
        steps, dt, dt_ns = self.steps_planned, self.dt_s, self.dt_ns
        epoch = self.epoch_ns
        inlet = self._inlet
        # UNIX deadlines on the monotonic clock (one mapping, taken now).
        mono0, unix0 = time.perf_counter_ns(), time.time_ns()
        off = mono0 - unix0
        prev_start = None
        sleep, perf = time.sleep, time.perf_counter_ns
        put = self._pub.put
        for k in range(steps):
            deadline = epoch + k * dt_ns + off
            while True:
                if self._interrupt:
                    self.interrupted = True
                    return
                left = deadline - perf()
                if left <= 30_000_000:
                    break
                sleep(min(left - 25_000_000, 50_000_000) / 1e9)
            left = deadline - perf()
            if left > SPIN_NS:
                sleep((left - SPIN_NS) / 1e9)
            while perf() < deadline:
                sleep(0)  # spin, letting the Zenoh callbacks have the GIL
            start = perf()
            lateness_ms = (start - deadline) / 1e6
            if lateness_ms > self.max_lateness_ms:
                self.max_lateness_ms = lateness_ms
            if start - deadline > dt_ns:
                self.late_steps += 1
            if prev_start is not None:
                self.periods_ms.append((start - prev_start) / 1e6)
            prev_start = start
            with self._control.lock:
                stop = self._control.stop
            if stop is not None:
                self._stopped(stop)
                return
            t = k * dt
            for _ in range(BOUNDS_PER_TICK):
                b = inlet.take_bound()
                if b is None:
                    break
                self.safe.set_bound(t, b.bound_s)
            a = inlet.take()
            if a is not None:
                s, at_ns = a
                since_ns = max(at_ns - epoch, 0)
                if self._receive(s, since_ns / 1e9) == ACCEPTED:
                    self.e2e_ns.append(since_ns - max(int(s.t_s * 1e9), 0))
            if self.safe.check(t, None if self.remote is None else self.remote.t_s):
                self.remote = None
                self._say(f"t = {t:.3f} s: remote sample too old: safe behaviour until fresh samples return")
            out, used = self._call(callback, k, t)
            put(wire.encode_state(k, t, out.q, out.dq))
            self._log.row(t, out.q, out.dq, used, out.log)
            if self._interrupt:
                self.interrupted = True
                return

    # ------------------------------------------------------------------ the end

    def _finish(self, ended_early: str | None) -> dict:
        try:
            self._log.close()
        except Exception:
            pass
        rx = dict(self.rx)
        c = getattr(self, "_control", None)
        if c is not None:
            with c.lock:
                self.link["control_ignored"] += c.ignored
                rx["undecodable"] += c.undecodable
                rx["non_finite"] += c.non_finite
        inlet = getattr(self, "_inlet", None)
        if inlet is not None:
            with inlet.lock:
                for key in ("stale", "non_finite", "undecodable", "inconsistent", "from_the_future", "superseded", "wrong_layout"):
                    rx[key] += inlet.rx[key]
                self.link["wrong_kind"] += inlet.wrong_kind
        realtime = self.clock == "realtime"
        report = {
            "role": self.role,
            "clock": self.clock,
            "run_id": self.run_id,
            "epoch_unix_ns": self.epoch_ns,
            "steps": self.k,
            "steps_planned": self.steps_planned,
            "interrupted": self.interrupted,
            "diverged_at_s": self.diverged_at_s,
            "external": True,
            "fingerprint": f"{self.fingerprint:016x}",
            "rx": rx,
            "link": dict(self.link),
            "loop_stats": None,
            "safe": self.safe.stats() if self.epoch_ns else None,
            "e2e_delay_ms": _quantiles([v / 1e6 for v in self.e2e_ns]) if realtime else None,
            "wall_s": self.wall_s,
            "ended_early": ended_early,
            "timing": (
                {
                    "period_ms": _quantiles(self.periods_ms),
                    "late_steps": self.late_steps,
                    "max_lateness_ms": self.max_lateness_ms,
                }
                if realtime
                else None
            ),
        }
        write_json_atomic(os.path.join(self.out, f"{self.role}.json"), json.dumps(report, indent=2) + "\n")
        self.report = report
        return report


# ------------------------------------------------------------------------------ join


def _check_common(role: str, run_id: str, clock: str, scn: Scenario) -> None:
    if role not in ROLES:
        raise TeleopError(f"role `{role}`: expected `master` or `slave`")
    if not isinstance(run_id, str) or not _RUN_ID.match(run_id):
        raise TeleopError(f"run id `{run_id}`: expected one chunk of [A-Za-z0-9._-]")
    if clock not in wire.CLOCK_CODES:
        raise TeleopError(f"clock `{clock}`: expected `realtime` or `sim`")
    if scn.layout != 0:
        raise TeleopError(
            f"controller `{scn.controller}` exchanges layout-{scn.layout} samples "
            f"({ {1: 'wave variables', 2: 'TDPA power samples', 3: 'environment models'}[scn.layout]}); this library plays only "
            "layout 0, the State sample (controllers acgt, ac, cac, pd, none)"
        )


def join(
    config: str | None = None,
    run_id: str = "teleop",
    role: str = "master",
    scenario: str | None = None,
    out: str = ".",
    clock: str = "realtime",
    connect: str | None = None,
    *,
    start_timeout_s: float = 30.0,
    stall_timeout_s: float = 10.0,
    quiet: bool = False,
    realtime_priority: bool = True,
) -> Side:
    """A side of run ``run_id`` for the two-link arm.

    ``config``: the side's Zenoh JSON5 configuration (``teleop creds`` writes it), used as
    it is. ``None`` only with ``connect`` (an endpoint such as ``tcp/127.0.0.1:7447``):
    an unauthenticated peer configuration like teleop's ``--insecure``. ``scenario``: the
    run's normalised ``scenario.toml`` (its FNV-1a 64 is the fingerprint the emulator
    compares). ``out``: where ``<role>.csv`` and ``<role>.json`` go. ``realtime_priority``:
    run the realtime loop on SCHED_FIFO when the OS allows it."""
    if scenario is None:
        raise TeleopError("join needs scenario= (the run's normalised scenario.toml)")
    try:
        scn = load_scenario(scenario)
    except ScenarioError as e:
        raise TeleopError(str(e)) from e
    _check_common(role, run_id, clock, scn)
    if config is None and not connect:
        raise TeleopError("no Zenoh configuration: give config= (the run's credentials kit) or, insecure, connect=")
    if config is not None and connect:
        raise TeleopError("connect= is only for an insecure join (config=None); the configuration file has its endpoints")
    try:
        columns = scn.columns()
    except ScenarioError as e:
        raise TeleopError(str(e)) from e
    return Side(
        role=role,
        run_id=run_id,
        clock=clock,
        scenario=scn,
        out=out,
        zenoh_config=config,
        connect=connect,
        columns=columns,
        joints=2,
        start_timeout_s=start_timeout_s,
        stall_timeout_s=stall_timeout_s,
        quiet=quiet,
        realtime_priority=realtime_priority,
    )


_JOIN_KEYS = ("role", "run_id", "clock", "zenoh_config", "connect", "scenario", "out", "fingerprint", "dt_s", "steps", "joints", "layout", "columns")


def join_file(
    path: str,
    *,
    start_timeout_s: float = 30.0,
    stall_timeout_s: float = 10.0,
    quiet: bool = False,
    realtime_priority: bool = True,
) -> Side:
    """A side from the join file ``teleop up --external ROLE`` writes (``OUT/external.json``).
    Refuses a file whose fingerprint, step or layout disagree with its scenario's."""
    try:
        with open(path, encoding="utf-8") as f:
            j = json.load(f)
    except (OSError, ValueError) as e:
        raise TeleopError(f"cannot read the join file {path}: {e}") from e
    missing = [k for k in _JOIN_KEYS if k not in j]
    if missing:
        raise TeleopError(f"join file {path}: missing {', '.join(missing)}")
    base = os.path.dirname(os.path.abspath(path))

    def rel(p):
        return p if p is None or os.path.isabs(p) else os.path.join(base, p)

    try:
        scn = load_scenario(rel(j["scenario"]))
    except ScenarioError as e:
        raise TeleopError(f"join file {path}: {e}") from e
    if j["layout"] != 0:
        raise TeleopError(
            f"join file {path}: the run exchanges layout-{j['layout']} samples (controller `{scn.controller}`); "
            "this library plays only layout 0, the State sample (controllers acgt, ac, cac, pd, none)"
        )
    _check_common(j["role"], j["run_id"], j["clock"], scn)
    if scn.fingerprint_hex != str(j["fingerprint"]).lower():
        raise TeleopError(
            f"join file {path}: fingerprint {j['fingerprint']} but the scenario {scn.path} hashes to "
            f"{scn.fingerprint_hex}: not this run's scenario"
        )
    if int(j["steps"]) != scn.steps or float(j["dt_s"]) != scn.dt_s:
        raise TeleopError(
            f"join file {path}: {j['steps']} steps of {j['dt_s']} s, the scenario {scn.steps} of {scn.dt_s} s"
        )
    joints = int(j["joints"])
    if scn.joints is not None and joints != scn.joints:
        raise TeleopError(f"join file {path}: {joints} joints, the scenario's arm {scn.joints}")
    columns = list(j["columns"])
    if scn.joints == 2 and columns != scn.columns():
        raise TeleopError(f"join file {path}: columns {columns} are not the two-link arm's log header")
    cfg = rel(j["zenoh_config"])
    if cfg is None and not j["connect"]:
        raise TeleopError(f"join file {path}: neither zenoh_config nor connect")
    return Side(
        role=j["role"],
        run_id=j["run_id"],
        clock=j["clock"],
        scenario=scn,
        out=rel(j["out"]),
        zenoh_config=cfg,
        connect=None if cfg is not None else j["connect"],
        columns=columns,
        joints=joints,
        start_timeout_s=start_timeout_s,
        stall_timeout_s=stall_timeout_s,
        quiet=quiet,
        realtime_priority=realtime_priority,
    )
