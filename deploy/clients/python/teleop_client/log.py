"""A side's log, ``<role>.csv``, in teleop's exact text format.

teleop writes floats as shortest round-trip text (the ``zmij`` crate): the same digits as
Python's ``repr(float)``, but ``+0.0`` is ``0.0``, ``-0.0`` is ``-0.0``, NaN is ``NaN``,
infinities are ``inf``/``-inf``, fixed notation for decimal exponents -5 ..= 15 (Python:
-4 ..= 15) and otherwise ``d.ddde-7`` / ``de+16`` (no zero padding of the exponent, where
Python writes ``e-07``). :func:`fmt` converts.
"""

from __future__ import annotations

import math
import os
import time

def fmt(v: float) -> str:
    """``v`` as teleop's CSV writes it."""
    r = repr(float(v))
    i = r.find("e")
    if i < 0:
        if r == "nan":
            return "NaN"
        return r  # fixed notation: identical (inf/-inf included)
    mant, exp = r[:i], int(r[i + 1 :])
    if exp == -5:
        neg = mant.startswith("-")
        digits = mant.lstrip("-").replace(".", "")
        return ("-" if neg else "") + "0.0000" + digits
    return f"{mant}e{'+' if exp >= 0 else '-'}{abs(exp)}"


def two_link_columns(joints: int = 2, params: int = 3, planar: bool = True) -> list[str]:
    """The log header of an arm of ``joints`` joints and ``params`` parameters
    (docs/scenarios.md, "Logs and metrics"); the paper's arm: 24 columns."""
    n = range(1, joints + 1)
    cols = ["t"]
    for name in ("q", "dq", "ddq", "tau", "tau_ext"):
        cols += [f"{name}{i}" for i in n]
    cols.append("tr")
    cols += [f"qr{i}" for i in n]
    cols += [f"dqr{i}" for i in n]
    cols += [f"theta{i}" for i in range(1, params + 1)]
    task = ["x", "y"] if planar else ["x", "y", "z"]
    cols += task
    cols += ["f" + c for c in task]
    cols.append("e_pc")
    return cols


class CsvLog:
    """Streams rows to ``path`` (the header first), flushed at least every
    ``flush_s`` so a killed process leaves its rows on disk."""

    def __init__(self, path: str, columns: list[str], joints: int, flush_s: float = 0.1):
        self.path = path
        self.columns = list(columns)
        self.index = {c: i for i, c in enumerate(self.columns)}
        self.joints = joints
        self.width = len(self.columns)
        for c in ["t", "tr"] + [f"{p}{i}" for p in ("q", "dq", "qr", "dqr") for i in range(1, joints + 1)]:
            if c not in self.index:
                raise ValueError(f"the log's columns have no `{c}`: {self.columns}")
        self._q = [self.index[f"q{i}"] for i in range(1, joints + 1)]
        self._dq = [self.index[f"dq{i}"] for i in range(1, joints + 1)]
        self._qr = [self.index[f"qr{i}"] for i in range(1, joints + 1)]
        self._dqr = [self.index[f"dqr{i}"] for i in range(1, joints + 1)]
        self._t = self.index["t"]
        self._tr = self.index["tr"]
        # One write(2) of whole lines per flush: a process killed at any moment leaves a
        # log of whole rows.
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._buf: list[str] = [",".join(self.columns) + "\n"]
        self._flush_s = flush_s
        self._last = time.monotonic()
        self.rows = 0
        self._nan_row = ["NaN"] * self.width
        self.flush()

    def row(self, t: float, q, dq, remote, extra: dict | None) -> None:
        """Row of step ``t``: this side's sample, the remote sample used (``None``: NaN),
        extra columns by name; every other column NaN."""
        r = list(self._nan_row)
        r[self._t] = fmt(t)
        for i, v in zip(self._q, q):
            r[i] = fmt(v)
        for i, v in zip(self._dq, dq):
            r[i] = fmt(v)
        if remote is not None:
            r[self._tr] = fmt(remote.t_s)
            for i, v in zip(self._qr, remote.q):
                r[i] = fmt(v)
            for i, v in zip(self._dqr, remote.dq):
                r[i] = fmt(v)
        if extra:
            for name, v in extra.items():
                j = self.index.get(name)
                if j is None:
                    raise KeyError(f"no log column `{name}` (columns: {','.join(self.columns)})")
                r[j] = fmt(v)
        self._buf.append(",".join(r) + "\n")
        self.rows += 1
        now = time.monotonic()
        if now - self._last >= self._flush_s:
            self.flush(now)

    def flush(self, now: float | None = None) -> None:
        if self._buf and self._fd is not None:
            data = "".join(self._buf).encode("ascii")
            self._buf.clear()
            view = memoryview(data)
            while view:
                n = os.write(self._fd, view)
                view = view[n:]
        self._last = time.monotonic() if now is None else now

    def close(self) -> None:
        if self._fd is None:
            return
        self.flush()
        try:
            os.fsync(self._fd)
        except OSError:
            pass
        os.close(self._fd)
        self._fd = None


def write_json_atomic(path: str, text: str) -> None:
    """Writes ``text`` to ``path`` through a temporary file and a rename."""
    d, name = os.path.split(path)
    tmp = os.path.join(d, f".{name}.partial-{os.getpid()}")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
