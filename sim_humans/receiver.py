"""Simulated person of the `handover` task: a robot arm offers an item, the person takes it.

The third shipped task, designed for what the first two do not exercise:

- **one end point decides**: a `Reach_Out` that *begins* while the robot's
  `Offer_Item` is still moving makes the robot pull back (`Retract_Arm`), whatever
  the reach's end: ending inside the offer (Allen `d`), with it (`f`) or after it
  (`oi`) are the same case; a reach that begins after the arm stopped is taken
  (`Release_Grip`). The label is the same in both cases: only its start point
  relative to the robot action tells them apart;
- **counting**: after the k-th `Retract_Arm` (default 3) the robot gives up
  (`say_Sorry`) and the session ends;
- labels with underscores and mixed case (`Offer_Item`, `wave_Off`).

Per offer the person reaches early, reaches late, waves the item off (the robot
stows it) or does nothing. The closed-loop interface (`new_session`, `respond`)
is the participant's and the inspector's, so the operator and replays drive it
the same way.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Iterable, Sequence

from tcg_bt.demonstrations import Action
from tcg_bt.files import token as quoted
from tcg_bt.protocols import script_turns

OFFER = "Offer_Item"
REACH, WAVE = "Reach_Out", "wave_Off"
ANSWERS = ("reach", "wave", "none")
TIMINGS = ("during", "overlap", "after")   # began and ended in the offer / began in it, ended after / after
ANSWER_LABELS = {"reach": REACH, "wave": WAVE}

Turn = tuple[str, "str | None"]   # (answer, timing); timing is None for "none"


@dataclass
class ReceiverConfig:
    """Distributions of the random person; ranges are (low, high) of a uniform draw."""

    # what the person does per offer: an early reach (began while the arm moved), a late
    # one, a wave-off, or nothing
    responses: dict[str, float] = field(
        default_factory=lambda: {"early": 0.3, "late": 0.35, "wave": 0.1, "none": 0.25})
    early_overlap: float = 0.5        # chance that an early reach ends after the offer (`oi`)
    wave_during: float = 0.3          # chance that a wave-off begins while the arm moves
    lead: tuple[float, float] = (0.25, 1.5)       # early: starts this long before the offer ends
    late_delay: tuple[float, float] = (0.2, 2.0)  # late: starts this long after the offer ends
    margin: float = 0.15              # an early response ending inside the offer ends this long before it
    tail: float = 0.15                # ... one ending after it ends at least this long after it
    start_lead: float = 0.2           # responses start at least this long after the offer starts
    duration: tuple[float, float] = (0.4, 1.5)

    def __post_init__(self) -> None:
        unknown = set(self.responses) - {"early", "late", "wave", "none"}
        if unknown or not self.responses or any(w < 0 for w in self.responses.values()) \
                or sum(self.responses.values()) <= 0:
            raise ValueError("responses must give non-negative weights to early, late, wave, none, "
                             f"got {self.responses}")
        for name in ("early_overlap", "wave_during"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        for name in ("lead", "late_delay", "duration"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high, got {(lo, hi)}")
        if self.late_delay[0] < 0.1:
            raise ValueError("late_delay must start at least 0.1 s after the offer (tolerance)")


def parse_script(text: str) -> list[Turn]:
    """Parse ``"reach@during, none, reach@after"``: per offer `reach`/`wave` with a timing, or `none`.

    Timings: `during` (began and ended while the arm moved), `overlap` (began while it
    moved, ended after), `after` (began after it stopped; the default).
    """
    return [_check_turn((answer.lower(), timing.lower() or None), f"turn {i}: ")
            for i, answer, timing, _token in script_turns(text)]


class Receiver:
    """The person an item is handed to; random or scripted (one turn per offer)."""

    def __init__(self, config: ReceiverConfig | None = None, script: Sequence[Turn] | None = None):
        self.config = config or ReceiverConfig()
        self.script = None if script is None else [_check_turn(t) for t in script]
        self.turn = 0
        self._rng = random.Random(0)
        self._counts: dict[str, int] = {}

    @classmethod
    def scripted(cls, turns: Sequence[Turn] | str, config: ReceiverConfig | None = None) -> "Receiver":
        """A person that plays `turns` (script text or (answer, timing) pairs); later offers: none."""
        return cls(config, parse_script(turns) if isinstance(turns, str) else turns)

    def new_session(self, rng: random.Random) -> None:
        """Start a session; `rng` drives every later draw."""
        self._rng = rng
        self.turn = 0
        self._counts = {}

    def _draw(self) -> Turn:
        c, rng = self.config, self._rng
        kinds = list(c.responses)
        kind = rng.choices(kinds, [c.responses[k] for k in kinds])[0]
        if kind == "none":
            return ("none", None)
        if kind == "early":
            return ("reach", "overlap" if rng.random() < c.early_overlap else "during")
        if kind == "late":
            return ("reach", "after")
        return ("wave", ("overlap" if rng.random() < 0.5 else "during")
                if rng.random() < c.wave_during else "after")

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        """The response (0 or 1 transition Action) to a robot action that just started.

        Only `Offer_Item` is answered; each offer consumes one turn.
        """
        if label != OFFER:
            return []
        if self.script is not None:
            turn = self.script[self.turn] if self.turn < len(self.script) else ("none", None)
        else:
            turn = self._draw()
        self.turn += 1
        answer, timing = turn
        if answer == "none":
            return []
        s, e = self._times(timing, start, expected_end)
        out = ANSWER_LABELS[answer]
        k = self._counts.get(out, 0)
        self._counts[out] = k + 1
        return [Action(out, round(s, 3), round(e, 3), True, k)]

    def _times(self, timing: str, o_start: float, o_end: float) -> tuple[float, float]:
        c, rng = self.config, self._rng
        dur = rng.uniform(*c.duration)
        if timing == "after":
            s = o_end + rng.uniform(*c.late_delay)
            return s, s + dur
        # began while the arm moved: at least start_lead after its start, at least
        # lead[0] before its end (never within the tolerance of either end point)
        lo = o_start + c.start_lead
        hi = o_end - c.lead[0]
        s = max(lo, o_end - rng.uniform(*c.lead))
        s = min(s, hi) if hi >= lo else (o_start + o_end) / 2
        if timing == "during":
            room = (o_end - c.margin) - s
            if room >= 0.1:
                return s, s + min(dur, room)
        return s, max(s + dur, o_end + c.tail)  # ended after the offer (also: no room inside it)


def _check_turn(turn: Iterable | str, where: str = "") -> Turn:
    answer, timing = (turn, None) if isinstance(turn, str) else tuple(turn)
    if answer not in ANSWERS:
        raise ValueError(f"{where}unknown answer {quoted(answer)}, expected one of {ANSWERS}")
    if answer == "none":
        if timing:
            raise ValueError(f"{where}'none' has no timing")
        return ("none", None)
    timing = timing or "after"
    if timing not in TIMINGS:
        raise ValueError(f"{where}unknown timing {quoted(timing)}, expected one of {TIMINGS}")
    return (answer, timing)
