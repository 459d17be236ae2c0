"""teleop's wire format (docs/wire-format.md): encode and decode every message a side
sends or receives.

Every message is little-endian with fixed-width fields and a 20-byte header
(``version`` u16 = 7, ``kind`` u16, ``seq`` u64, ``t_s`` f64). A decoder rejects, in the
order the docs give: fewer than 20 bytes, another version, an unknown kind, a ``joints``
outside 1..=8, a length other than the kind's (for ``Steps``/``States`` a ``layout``
other than 0, 1, 2, 3 first, then the counts against the length), an entry tick out of
range or order, a ``States`` sample out of sequence, and any NaN or infinity
(:class:`NonFinite`), except the samples' ``q``, ``dq`` and port values inside ``Steps``
and ``States`` (a diverged plant's samples travel; the receiver counts them).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

VERSION = 7
HEADER_BYTES = 20
MAX_MESSAGE_BYTES = 60 * 1024  # the largest message a decoder accepts
SEND_MESSAGE_BYTES = 30 * 1024  # the largest one sent: inside one batch of any Zenoh link
MAX_JOINTS = 8

KIND_STATE = 1
KIND_STEPS = 2
KIND_RUN_INFO = 3
KIND_STOP = 4
KIND_BOUND = 5
KIND_STATES = 6
KIND_ROWS = 7
KIND_WAVE = 8
KIND_POWER = 9
KIND_MODEL = 10
KINDS = {1, 2, 3, 4, 5, 6, 7, 8, 9, 10}

#: Layouts: 0 the state (q, dq), 1 wave (+ w, int, energy), 2 power (+ f, e_in), 3 model
#: (+ the six values of MODEL_NAMES, whatever the joint count).
LAYOUT_STATE, LAYOUT_WAVE, LAYOUT_POWER, LAYOUT_MODEL = 0, 1, 2, 3
#: Arrays per joint after q and dq, per layout.
PORT_ARRAYS = {0: 0, 1: 3, 2: 2, 3: 0}
PORT_NAMES = {0: (), 1: ("w", "int", "energy"), 2: ("f", "e_in"), 3: ()}
#: Values after the per-joint arrays whatever the joint count, per layout.
PORT_FIXED = {0: 0, 1: 0, 2: 0, 3: 6}
#: The model's values in wire order (a layout-3 sample's ``port`` is one tuple of them).
MODEL_NAMES = ("normal_x", "normal_y", "normal_z", "d_m", "k_n_per_m", "b_ns_per_m")
#: The single-sample kind of each layout.
SAMPLE_KIND = {0: KIND_STATE, 1: KIND_WAVE, 2: KIND_POWER, 3: KIND_MODEL}
LAYOUT_OF_KIND = {KIND_STATE: 0, KIND_WAVE: 1, KIND_POWER: 2, KIND_MODEL: 3}

CLOCK_SIM, CLOCK_REALTIME = 0, 1
CLOCK_NAMES = {CLOCK_SIM: "sim", CLOCK_REALTIME: "realtime"}
CLOCK_CODES = {"sim": CLOCK_SIM, "realtime": CLOCK_REALTIME}

STOP_INTERRUPTED, STOP_FAILED = 1, 2

RUN_INFO_BYTES = HEADER_BYTES + 34
STOP_BYTES = HEADER_BYTES + 18
BOUND_BYTES = HEADER_BYTES + 8
STEPS_BASE_BYTES = HEADER_BYTES + 44
STATES_BASE_BYTES = HEADER_BYTES + 20
ROWS_BASE_BYTES = HEADER_BYTES + 16
TICK_BOUND_BYTES = 16

_HEADER = struct.Struct("<HHQd")
_U16 = struct.Struct("<H")
_U64 = struct.Struct("<Q")


class CodecError(ValueError):
    """Bytes that are not a valid message (counted as ``rx.undecodable``)."""


class NonFinite(CodecError):
    """A NaN or infinity where the format forbids one (counted as ``rx.non_finite``)."""

    def __init__(self, field_name: str):
        super().__init__(f"non-finite value in field `{field_name}`")
        self.field = field_name


def state_bytes(layout: int, joints: int) -> int:
    """Bytes of a single-sample message (``State``/``Wave``/``Power``/``Model``)."""
    return HEADER_BYTES + 2 + 8 * (joints * (2 + PORT_ARRAYS[layout]) + PORT_FIXED[layout])


def sample_bytes(layout: int, joints: int) -> int:
    """Bytes of one sample inside ``States`` (seq, t_s, q, dq, port)."""
    return 16 + 8 * (joints * (2 + PORT_ARRAYS[layout]) + PORT_FIXED[layout])


def delivery_bytes(layout: int, joints: int) -> int:
    """Bytes of one delivery inside ``Steps`` (tick, then a sample)."""
    return 8 + sample_bytes(layout, joints)


def max_samples(layout: int, joints: int) -> int:
    """Most samples one ``States`` message sent holds."""
    return (SEND_MESSAGE_BYTES - STATES_BASE_BYTES) // sample_bytes(layout, joints)


@dataclass(frozen=True)
class WireSample:
    """A remote sample as it travels: seq, t_s, q, dq (and the port's arrays: one tuple
    per per-joint array, or for layout 3 one tuple of the six :data:`MODEL_NAMES`)."""

    seq: int
    t_s: float
    q: tuple
    dq: tuple
    layout: int = 0
    port: tuple = ()

    @property
    def joints(self) -> int:
        return len(self.q)

    def is_finite(self) -> bool:
        return (
            math.isfinite(self.t_s)
            and all(math.isfinite(v) for v in self.q)
            and all(math.isfinite(v) for v in self.dq)
            and all(math.isfinite(v) for a in self.port for v in a)
        )


@dataclass
class Steps:
    seq: int  # first tick k
    t_s: float
    layout: int
    joints: int
    order: int
    received: int
    ticks: int
    bounds: list = field(default_factory=list)  # [(tick, bound_s)]
    deliveries: list = field(default_factory=list)  # [(tick, WireSample)]


@dataclass
class States:
    first: int
    t_s: float
    layout: int
    joints: int
    orders: int
    samples: list  # [WireSample]


@dataclass(frozen=True)
class RunInfo:
    seq: int
    t_s: float
    epoch_unix_ns: int
    fingerprint: int
    steps: int
    dt_ns: int
    clock: int


@dataclass(frozen=True)
class Stop:
    seq: int
    t_s: float
    reason: int
    epoch_unix_ns: int
    fingerprint: int


@dataclass(frozen=True)
class Bound:
    seq: int
    t_s: float
    bound_s: float


@dataclass(frozen=True)
class Rows:
    first: int
    t_s: float
    columns: int
    values: tuple


# --------------------------------------------------------------------------- encode


def _header(kind: int, seq: int, t_s: float) -> bytes:
    return _HEADER.pack(VERSION, kind, seq, t_s)


def encode_state(seq: int, t_s: float, q, dq) -> bytes:
    """A ``State`` (layout 0) of ``len(q)`` joints."""
    n = len(q)
    if n != len(dq) or not 1 <= n <= MAX_JOINTS:
        raise CodecError(f"a State needs 1..=8 joints and as many dq as q (got {n}, {len(dq)})")
    return _header(KIND_STATE, seq, t_s) + struct.pack(f"<H{2 * n}d", n, *q, *dq)


def encode_states(first: int, orders: int, samples, joints: int) -> bytes:
    """A ``States`` batch (layout 0) of consecutive samples ``(seq, t_s, q, dq)`` from
    ``first``; header ``t_s`` is the first sample's (0 when empty)."""
    if len(samples) > max_samples(0, joints):
        raise CodecError("too many samples for one States message")
    t0 = samples[0][1] if samples else 0.0
    parts = [_header(KIND_STATES, first, t0), struct.pack("<HHQQ", 0, joints, orders, len(samples))]
    fmt = struct.Struct(f"<Qd{2 * joints}d")
    for i, (seq, t_s, q, dq) in enumerate(samples):
        if seq != first + i or len(q) != joints or len(dq) != joints:
            raise CodecError("a States batch needs consecutive samples of its joint count")
        parts.append(fmt.pack(seq, t_s, *q, *dq))
    return b"".join(parts)


def encode_run_info(r: RunInfo) -> bytes:
    return _header(KIND_RUN_INFO, r.seq, r.t_s) + struct.pack(
        "<QQQQH", r.epoch_unix_ns, r.fingerprint, r.steps, r.dt_ns, r.clock
    )


def encode_stop(s: Stop) -> bytes:
    return _header(KIND_STOP, s.seq, s.t_s) + struct.pack("<HQQ", s.reason, s.epoch_unix_ns, s.fingerprint)


def encode_bound(b: Bound) -> bytes:
    return _header(KIND_BOUND, b.seq, b.t_s) + struct.pack("<d", b.bound_s)


def encode_steps(m: Steps) -> bytes:
    """A ``Steps`` message (what the emulator sends; used by the tests)."""
    n, lay = m.joints, m.layout
    parts = [
        _header(KIND_STEPS, m.seq, m.t_s),
        struct.pack("<HHQQQQ", lay, n, m.order, m.received, m.ticks, len(m.bounds)),
    ]
    for k, b in m.bounds:
        parts.append(struct.pack("<Qd", k, b))
    parts.append(_U64.pack(len(m.deliveries)))
    for k, s in m.deliveries:
        vals = list(s.q) + list(s.dq) + [v for a in s.port for v in a]
        parts.append(struct.pack(f"<QQd{len(vals)}d", k, s.seq, s.t_s, *vals))
    out = b"".join(parts)
    if len(out) > SEND_MESSAGE_BYTES:
        raise CodecError("Steps message over the size limit")
    return out


# --------------------------------------------------------------------------- decode


def _finite(name: str, v: float) -> None:
    if not math.isfinite(v):
        raise NonFinite(name)


def _u16(b: bytes, at: int, what: str) -> int:
    if len(b) < at + 2:
        raise CodecError(f"{what} message of {len(b)} bytes is too short")
    return _U16.unpack_from(b, at)[0]


def _joints(b: bytes, at: int, what: str) -> int:
    v = _u16(b, at, what)
    if v == 0 or v > MAX_JOINTS:
        raise CodecError(f"field `joints` has invalid value {v}")
    return v


def _layout(b: bytes, what: str) -> int:
    v = _u16(b, HEADER_BYTES, what)
    if v not in PORT_ARRAYS:
        raise CodecError(f"field `layout` has invalid value {v}")
    return v


def _count(b: bytes, at: int, what: str, expected_min: int) -> int:
    if len(b) < at + 8:
        raise CodecError(f"{what} message of {len(b)} bytes, expected at least {expected_min}")
    return _U64.unpack_from(b, at)[0]


def _exact(what: str, expected: int, got: int) -> None:
    if expected != got:
        raise CodecError(f"{what} message of {got} bytes, expected {expected}")


def _sample_at(b: bytes, at: int, layout: int, n: int) -> WireSample:
    arrays = 2 + PORT_ARRAYS[layout]
    seq, t_s = struct.unpack_from("<Qd", b, at)
    vals = struct.unpack_from(f"<{arrays * n + PORT_FIXED[layout]}d", b, at + 16)
    q, dq = vals[:n], vals[n : 2 * n]
    return WireSample(seq, t_s, q, dq, layout, _port(vals, layout, n))


def _port(vals, layout: int, n: int) -> tuple:
    """The port of a sample whose values (q, dq, then the port's) are ``vals``."""
    arrays = 2 + PORT_ARRAYS[layout]
    port = tuple(vals[i * n : (i + 1) * n] for i in range(2, arrays))
    if PORT_FIXED[layout]:
        port += (tuple(vals[arrays * n :]),)
    return port


def _out_of_order(first: int, ticks: int, entries) -> int | None:
    end = first + max(ticks, 1)
    prev = first
    for t in entries:
        if t < prev or not first <= t < end:
            return t
        prev = t
    return None


def decode(b: bytes):
    """Decodes and validates one message; returns a :class:`WireSample` (``State``,
    ``Wave``, ``Power``), :class:`Steps`, :class:`States`, :class:`RunInfo`, :class:`Stop`,
    :class:`Bound` or :class:`Rows`. Raises :class:`CodecError` (or :class:`NonFinite`)."""
    b = bytes(b)
    n = len(b)
    if n > MAX_MESSAGE_BYTES:
        raise CodecError(f"message of {n} bytes exceeds the {MAX_MESSAGE_BYTES}-byte limit")
    if n < HEADER_BYTES:
        raise CodecError(f"message of {n} bytes is shorter than the 20-byte header")
    version, kind, seq, t_s = _HEADER.unpack_from(b, 0)
    if version != VERSION:
        raise CodecError(f"wire version {version}, expected {VERSION}")
    if kind not in KINDS:
        raise CodecError(f"unknown message kind {kind}")
    if kind in LAYOUT_OF_KIND:
        layout = LAYOUT_OF_KIND[kind]
        j = _joints(b, HEADER_BYTES, "sample")
        _exact("sample", state_bytes(layout, j), n)
        arrays = 2 + PORT_ARRAYS[layout]
        vals = struct.unpack_from(f"<{arrays * j + PORT_FIXED[layout]}d", b, 22)
        _finite("t_s", t_s)
        names = ("q", "dq") + PORT_NAMES[layout]
        for a, name in enumerate(names):
            for i in range(j):
                _finite(f"{name}{i + 1}", vals[a * j + i])
        if PORT_FIXED[layout]:
            for name, v in zip(MODEL_NAMES, vals[arrays * j :]):
                _finite(name, v)
        return WireSample(seq, t_s, vals[:j], vals[j : 2 * j], layout, _port(vals, layout, j))
    if kind == KIND_STEPS:
        layout = _layout(b, "Steps")
        j = _joints(b, HEADER_BYTES + 2, "Steps")
        nb = _count(b, HEADER_BYTES + 28, "Steps", STEPS_BASE_BYTES)
        at = nb * TICK_BOUND_BYTES + HEADER_BYTES + 36
        nd = _count(b, at, "Steps", at + 8)
        expected = STEPS_BASE_BYTES + nb * TICK_BOUND_BYTES + nd * delivery_bytes(layout, j)
        _exact("Steps", expected, n)
        order, received, ticks = struct.unpack_from("<QQQ", b, 24)
        bounds = [struct.unpack_from("<Qd", b, HEADER_BYTES + 36 + 16 * i) for i in range(nb)]
        d0 = at + 8
        size = delivery_bytes(layout, j)
        deliveries = []
        for i in range(nd):
            o = d0 + i * size
            deliveries.append((_U64.unpack_from(b, o)[0], _sample_at(b, o + 8, layout, j)))
        _finite("t_s", t_s)
        bad = _out_of_order(seq, ticks, (k for k, _ in bounds))
        if bad is not None:
            raise CodecError(f"field `bounds.tick` has invalid value {bad}")
        bad = _out_of_order(seq, ticks, (k for k, _ in deliveries))
        if bad is not None:
            raise CodecError(f"field `deliveries.tick` has invalid value {bad}")
        for _, bound in bounds:
            _finite("bound_s", bound)
            if bound < 0.0:
                raise CodecError("field `bound_s` has invalid value 0")
        for _, d in deliveries:
            _finite("t_s", d.t_s)
        return Steps(seq, t_s, layout, j, order, received, ticks, bounds, deliveries)
    if kind == KIND_STATES:
        layout = _layout(b, "States")
        j = _joints(b, HEADER_BYTES + 2, "States")
        c = _count(b, HEADER_BYTES + 12, "States", STATES_BASE_BYTES)
        _exact("States", STATES_BASE_BYTES + c * sample_bytes(layout, j), n)
        (orders,) = _U64.unpack_from(b, 24)
        size = sample_bytes(layout, j)
        samples = [_sample_at(b, STATES_BASE_BYTES + i * size, layout, j) for i in range(c)]
        _finite("t_s", t_s)
        for i, s in enumerate(samples):
            if s.seq != seq + i:
                raise CodecError(f"field `samples.seq` has invalid value {s.seq}")
            _finite("t_s", s.t_s)
        return States(seq, t_s, layout, j, orders, samples)
    if kind == KIND_ROWS:
        nv = _count(b, HEADER_BYTES + 8, "Rows", ROWS_BASE_BYTES)
        _exact("Rows", ROWS_BASE_BYTES + nv * 8, n)
        (w,) = _U64.unpack_from(b, HEADER_BYTES)
        _finite("t_s", t_s)
        if w == 0 or w > 256:
            raise CodecError(f"field `columns` has invalid value {w}")
        if nv % w:
            raise CodecError(f"field `values` has invalid value {nv}")
        return Rows(seq, t_s, w, struct.unpack_from(f"<{nv}d", b, ROWS_BASE_BYTES))
    if kind == KIND_RUN_INFO:
        _exact("RunInfo", RUN_INFO_BYTES, n)
        epoch, fp, steps, dt_ns, clock = struct.unpack_from("<QQQQH", b, HEADER_BYTES)
        _finite("t_s", t_s)
        if clock not in CLOCK_NAMES:
            raise CodecError(f"field `clock` has invalid value {clock}")
        return RunInfo(seq, t_s, epoch, fp, steps, dt_ns, clock)
    if kind == KIND_STOP:
        _exact("Stop", STOP_BYTES, n)
        reason, epoch, fp = struct.unpack_from("<HQQ", b, HEADER_BYTES)
        _finite("t_s", t_s)
        return Stop(seq, t_s, reason, epoch, fp)
    # KIND_BOUND
    _exact("Bound", BOUND_BYTES, n)
    (bound,) = struct.unpack_from("<d", b, HEADER_BYTES)
    _finite("t_s", t_s)
    _finite("bound_s", bound)
    if bound < 0.0:
        raise CodecError("field `bound_s` has invalid value 0")
    return Bound(seq, t_s, bound)


def fingerprint(data: bytes) -> int:
    """FNV-1a 64 of ``data`` (the bytes of the run's normalised ``scenario.toml``)."""
    h = 0xCBF29CE484222325
    for byte in data:
        h ^= byte
        h = (h * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h
