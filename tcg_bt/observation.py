"""One human action as perception reports it."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any


@dataclass(frozen=True)
class Observation:
    """`end` is None while the action is still going on.

    Perception that reports onsets posts `Observation(label, start)` and, at the
    offset, posts it again with its `end`; a complete observation can be posted
    once, after it ended. `confidence` (0..1), where perception gives one, lets
    the selector ignore weak detections and moves the perception model's gate.
    `id`, where perception gives one (any hashable: a track id, an utterance
    number), says which onset an offset report closes: without it the offset
    closes the open observation of the same label that began within the
    tolerance, so a fragment starting next to a real onset could cut it short.
    """

    label: str
    start: float
    end: float | None = None
    confidence: float | None = None
    id: Any = None
