"""The safe behaviour (docs/distributed.md, "Life cycle and safe behaviour"), the same
rule as teleop's ``teleop_common::safe``.

The held remote sample is dropped when it is older than the bound in force plus
``safe.margin_ms``; a fresh sample ends the safe behaviour only if it is at most
bound + margin/2 old when it arrives (hysteresis). When the bound falls, the larger one
stays in force for its own length plus the margin. Until the channel gives a bound the
rule does nothing.
"""

from __future__ import annotations


class SafeRule:
    def __init__(self, enabled: bool = True, margin_s: float = 1.0):
        self.enabled = enabled
        self.margin_s = margin_s
        self.bound_s: float | None = None
        self.old: tuple[float, float] | None = None  # (bound, until)
        self.in_safe = False
        self.since: float | None = None
        self.max_age_s = 0.0
        self.entries = 0
        self.steps = 0
        self.first_at_s: float | None = None
        self.last_resume_at_s: float | None = None
        self.bound_changes = 0
        self.too_old_to_resume = 0

    def set_bound(self, t_s: float, bound_s: float) -> None:
        if self.bound_s == bound_s:
            return  # a repeat
        self.bound_changes += 1
        prev = self._bound_in_force(t_s)
        if prev is not None and bound_s < prev:
            until = t_s + prev + self.margin_s
            if self.old is not None and self.old[0] >= prev:
                self.old = (self.old[0], max(self.old[1], until))
            else:
                self.old = (prev, until)
        self.bound_s = bound_s
        limit = self.limit(t_s)
        if limit is not None:
            self.max_age_s = max(self.max_age_s, limit)

    def _bound_in_force(self, t_s: float) -> float | None:
        if self.bound_s is None:
            return None
        if self.old is not None and t_s < self.old[1]:
            return max(self.bound_s, self.old[0])
        return self.bound_s

    def limit(self, t_s: float) -> float | None:
        b = self._bound_in_force(t_s)
        return None if b is None else b + self.margin_s

    def check(self, t_s: float, remote_t_s: float | None) -> bool:
        """Before the step at ``t_s``: True when the rule enters now (drop the sample)."""
        if not self.enabled:
            return False
        enter = False
        if not self.in_safe and remote_t_s is not None:
            limit = self.limit(t_s)
            if limit is not None and t_s - remote_t_s > limit:
                self.entries += 1
                if self.first_at_s is None:
                    self.first_at_s = t_s
                self.in_safe = True
                self.since = t_s
                enter = True
        if self.in_safe:
            self.steps += 1
        return enter

    def fresh(self, now_s: float, sample_t_s: float) -> bool:
        """A sample newer than every one seen arrived at ``now_s``: may it be used?"""
        if not self.in_safe:
            return True
        b = self._bound_in_force(now_s)
        exit_limit = float("inf") if b is None else b + self.margin_s / 2.0
        if now_s - sample_t_s <= exit_limit:
            self.in_safe = False
            self.last_resume_at_s = now_s
            return True
        self.too_old_to_resume += 1
        return False

    def stats(self) -> dict:
        return {
            "max_age_s": self.max_age_s,
            "entries": self.entries,
            "steps": self.steps,
            "first_at_s": self.first_at_s,
            "last_resume_at_s": self.last_resume_at_s,
            "in_safe_at_end_since_s": self.since if self.in_safe else None,
            "bound_changes": self.bound_changes,
            "too_old_to_resume": self.too_old_to_resume,
        }
