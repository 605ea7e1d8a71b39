"""One human action as perception reports it."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Observation:
    """`end` is None while the action is still going on.

    Perception that reports onsets posts `Observation(label, start)` and, at the
    offset, posts it again with its `end`; a complete observation can be posted
    once, after it ended. `confidence` (0..1), where perception gives one, lets
    the selector ignore weak detections.
    """

    label: str
    start: float
    end: float | None = None
    confidence: float | None = None
