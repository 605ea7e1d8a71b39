"""Simulated inspector of the Sawyer packaging task (paper, section V-B).

The paper complemented its 5 real demonstrations with simulated ones "in which the
start and end times of the human actions were generated at random"; this is that
human. Inspection lengths are spread wide enough that the next PICK finds the last
inspection finished before it, ending during it, or still running, which is what
the robot's placement rule depends on.
"""
from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Sequence

from tcg_bt.demonstrations import Action

INSPECTED = {"P_DQA": "detailed", "P_SQA": "superficial"}  # P_BOX is never inspected

Inspection = tuple[float, float]  # (delay after the placement ends, duration)


@dataclass
class InspectorConfig:
    """Uniform (low, high) ranges, in seconds, of the inspector's timing."""

    delay: tuple[float, float] = (0.1, 1.0)          # INS starts this long after the placement ends
    detailed: tuple[float, float] = (3.0, 14.0)      # INS duration after P_DQA
    superficial: tuple[float, float] = (1.5, 6.0)    # INS duration after P_SQA

    def __post_init__(self) -> None:
        for name in ("delay", "detailed", "superficial"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high, got {(lo, hi)}")


class Inspector:
    """Inspects each item put in a QA area; random or scripted per inspection."""

    def __init__(self, config: InspectorConfig | None = None,
                 script: Sequence[float | Inspection] | None = None):
        self.config = config or InspectorConfig()
        self.script = None if script is None else [_check(x) for x in script]
        self.count = 0
        self._rng = random.Random(0)

    @classmethod
    def scripted(cls, inspections: Sequence[float | Inspection],
                 config: InspectorConfig | None = None) -> "Inspector":
        """Inspections given as durations or (delay, duration) pairs, in order.

        A bare duration gets a random delay; inspections beyond the script are random.
        """
        return cls(config, inspections)

    def new_session(self, rng: random.Random) -> None:
        """Start a session; `rng` drives every later draw."""
        self._rng = rng
        self.count = 0

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        """The inspection (0 or 1 INS Action) of a placement that just started."""
        kind = INSPECTED.get(label)
        if kind is None:
            return []
        c, rng = self.config, self._rng
        given = self.script[self.count] if self.script and self.count < len(self.script) else None
        if isinstance(given, tuple):
            delay, dur = given
        else:
            delay = rng.uniform(*c.delay)
            dur = given if given is not None else rng.uniform(*getattr(c, kind))
        k = self.count
        self.count += 1
        s = round(expected_end + delay, 3)
        return [Action("INS", s, round(s + dur, 3), True, k)]


def _check(item: float | Inspection) -> float | Inspection:
    if isinstance(item, (tuple, list)):
        delay, dur = (float(x) for x in item)
        if not (0 <= delay < math.inf and 0 <= dur < math.inf):     # NaN too (an XML script=)
            raise ValueError(f"inspection delay and duration must be finite and >= 0, got {item}")
        return (delay, dur)
    if not 0 <= float(item) < math.inf:
        raise ValueError(f"inspection duration must be finite and >= 0, got {item}")
    return float(item)
