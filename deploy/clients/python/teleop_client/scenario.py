"""What a side needs to know of a scenario (docs/scenarios.md), read with ``tomllib``.

Only what the protocol and the log need: ``dt_s``, ``duration_s`` (so ``steps`` =
round(duration_s / dt_s)), the controller's sample layout, the arm's joint count, the
``[safe]`` rule, and the scenario's tables for examples that model an arm (``raw``).
The fingerprint is FNV-1a 64 over the file's bytes: it equals teleop's only for the
*normalised* ``scenario.toml`` a teleop run directory holds (``teleop sim``/``teleop up``
write it: the scenario after every ``--set``, every default spelled out).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field

from . import wire
from .log import two_link_columns

#: Controller kind → sample layout (docs/wire-format.md).
LAYOUTS = {"acgt": 0, "ac": 0, "cac": 0, "pd": 0, "none": 0, "wave": 1, "tdpa": 2, "mmt": 3}


class ScenarioError(ValueError):
    pass


@dataclass
class Scenario:
    path: str
    bytes: bytes
    raw: dict
    dt_s: float
    duration_s: float
    steps: int
    dt_ns: int
    controller: str
    layout: int
    joints: int | None  # None: an arm from URDF (the join file says)
    safe_enabled: bool
    safe_margin_s: float
    fingerprint: int = field(init=False)

    def __post_init__(self):
        self.fingerprint = wire.fingerprint(self.bytes)

    @property
    def fingerprint_hex(self) -> str:
        return f"{self.fingerprint:016x}"

    def columns(self) -> list[str]:
        """The log header for the paper's two-link arm (24 columns)."""
        if self.joints != 2 or "urdf" in self.raw.get("robot", {}):
            raise ScenarioError(
                f"{self.path}: an arm from URDF: its log columns depend on its base parameters; "
                "join with the file `teleop up --external` writes (it lists `columns`)"
            )
        return two_link_columns(2, 3, True)

    def section(self, dotted: str) -> dict:
        d = self.raw
        for part in dotted.split("."):
            d = d.get(part, {}) if isinstance(d, dict) else {}
        return d if isinstance(d, dict) else {}


def load(path: str) -> Scenario:
    try:
        with open(path, "rb") as f:
            data = f.read()
    except OSError as e:
        raise ScenarioError(f"cannot read the scenario {path}: {e}") from e
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ScenarioError(f"{path}: not TOML: {e}") from e
    for key in ("duration_s", "dt_s"):
        if not isinstance(raw.get(key), (int, float)):
            raise ScenarioError(f"{path}: scenario key `{key}` missing or not a number")
    dt_s, duration_s = float(raw["dt_s"]), float(raw["duration_s"])
    if not (math.isfinite(dt_s) and 1e-6 <= dt_s <= 0.1):
        raise ScenarioError(f"{path}: scenario key `dt_s`: expected a period in [1e-6, 0.1] s, got {dt_s}")
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise ScenarioError(f"{path}: scenario key `duration_s`: expected > 0, got {duration_s}")
    steps = int(_round_half_away(duration_s / dt_s))
    dt_ns = int(_round_half_away(dt_s * 1e9))
    kind = raw.get("controller", {}).get("kind", "acgt")
    if kind not in LAYOUTS:
        raise ScenarioError(f"{path}: scenario key `controller.kind`: unknown controller `{kind}`")
    robot = raw.get("robot", {})
    joints = None if "urdf" in robot else 2
    safe = raw.get("safe", {})
    margin_ms = float(safe.get("margin_ms", 1000.0))
    return Scenario(
        path=path,
        bytes=data,
        raw=raw,
        dt_s=dt_s,
        duration_s=duration_s,
        steps=steps,
        dt_ns=dt_ns,
        controller=kind,
        layout=LAYOUTS[kind],
        joints=joints,
        safe_enabled=bool(safe.get("enabled", True)),
        safe_margin_s=margin_ms / 1e3,
    )


def _round_half_away(x: float) -> float:
    """Rust's ``f64::round`` (half away from zero), not Python's banker's rounding."""
    a = abs(x)
    r = math.floor(a)
    if a - r >= 0.5:  # exact: a - floor(a) has no rounding error
        r += 1
    return math.copysign(r, x)
