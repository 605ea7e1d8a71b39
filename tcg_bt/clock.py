"""Clocks are injected: library code reads time only from the clock it is given.

A simulated session advances a `SimClock` itself, so it runs far faster than
real time and gives the same result every run; a robot uses `WallClock`, and a
ROS node a clock that reads the ROS time (`tcg_bt.ros`).
"""
from __future__ import annotations

import time
from typing import Protocol


class Clock(Protocol):
    def now(self) -> float: ...


class SimClock:
    """Simulated time in seconds; only `advance` moves it."""

    def __init__(self, start: float = 0.0):
        self._t = float(start)

    def now(self) -> float:
        return self._t

    def advance(self, seconds: float) -> float:
        if seconds < 0:
            raise ValueError(f"cannot advance a clock by {seconds} s")
        self._t += seconds
        return self._t

    def set(self, t: float) -> None:
        if t < self._t:
            raise ValueError(f"cannot move a clock back from {self._t} to {t}")
        self._t = float(t)

    def __repr__(self) -> str:
        return f"SimClock({self._t:.3f})"


class WallClock:
    """Monotonic wall time in seconds since the clock was made."""

    def __init__(self) -> None:
        self._origin = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._origin
