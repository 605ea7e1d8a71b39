"""Simulated participant of the NAO object-naming intervention (paper, section V-A).

Stands in for the 11 study subjects: each session either ends in a CORRECT answer
at some turn or never does, and every answer has a timing mode relative to the
robot utterance (`after`, `overlap`, `during`) so the learner sees the parallel
interval relations the paper is about. The closed-loop interface (`new_session`,
`respond`) is shared with the inspector, so the operator, behaviour-tree leaves
and replay can drive either human the same way.
"""
from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Iterable, Sequence

from tcg_bt.demonstrations import Action
from tcg_bt.files import token as quoted
from tcg_bt.protocols import script_turns
from tcg_bt.tasks import OBJECT_NAMING

ANSWERS = ("correct", "incorrect", "silent")
TIMINGS = ("after", "overlap", "during")
ANSWER_LABELS = {"correct": "CORRECT", "incorrect": "INCORRECT"}
ANSWERED = OBJECT_NAMING.answered   # ("COMMAND", "PROMPT")

Turn = tuple[str, "str | None"]  # (answer, timing); timing is None for silence


def _round(t: float) -> float:
    return round(t, 3)


@dataclass
class ParticipantConfig:
    """Distributions of the random participant; ranges are (low, high) of a uniform draw."""

    p_success: float = 2 / 3          # chance that the session ever gets a CORRECT
    p_incorrect: float = 0.5          # a non-correct turn is INCORRECT with this chance, else silent
    timing: dict[str, float] = field(
        default_factory=lambda: {"after": 0.6, "overlap": 0.2, "during": 0.2})
    correct_turn_weights: Sequence[float] | None = None  # over turns 0..max_prompts; None = uniform
    max_prompts: int = 4              # turns planned: the COMMAND and this many PROMPTs
    after_delay: tuple[float, float] = (0.3, 1.5)   # `after`: start = utterance end + delay
    overlap_lead: tuple[float, float] = (0.2, 0.8)  # `overlap`: start = utterance end - lead
    overlap_tail: float = 0.15        # `overlap` response ends at least this long after the utterance
    during_margin: float = 0.15       # `during` response ends at least this long before the utterance
    during_lead: float = 0.1          # ... and starts at least this long after the utterance starts
    duration: tuple[float, float] = (0.5, 1.2)      # response duration
    during_finish: float = 0.0        # chance that a `during` answer ends with the utterance (`f`)

    def __post_init__(self) -> None:
        for name in ("p_success", "p_incorrect", "during_finish"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)}")
        unknown = set(self.timing) - set(TIMINGS)
        if unknown or not self.timing or any(w < 0 for w in self.timing.values()) \
                or sum(self.timing.values()) <= 0:
            raise ValueError(f"timing must give non-negative weights to {TIMINGS}, got {self.timing}")
        if self.max_prompts < 0:
            raise ValueError(f"max_prompts must be >= 0, got {self.max_prompts}")
        if self.correct_turn_weights is not None and len(self.correct_turn_weights) != self.max_prompts + 1:
            raise ValueError("correct_turn_weights needs one weight per turn 0..max_prompts")
        for name in ("after_delay", "overlap_lead", "duration"):
            lo, hi = getattr(self, name)
            if not 0 <= lo <= hi:
                raise ValueError(f"{name} must be (low, high) with 0 <= low <= high, got {(lo, hi)}")


def parse_script(text: str) -> list[Turn]:
    """Parse a script like ``"incorrect, silent, correct@overlap"`` (timing defaults to `after`)."""
    turns: list[Turn] = []
    for i, answer, timing, token in script_turns(text):
        answer, timing = answer.lower(), timing.lower()
        if answer not in ANSWERS:
            raise ValueError(f"turn {i}: unknown answer {quoted(answer)}, expected one of {ANSWERS}")
        if answer == "silent":
            if timing:
                raise ValueError(f"turn {i}: silence has no timing ({token!r})")
            turns.append(("silent", None))
            continue
        timing = timing or "after"
        if timing not in TIMINGS:
            raise ValueError(f"turn {i}: unknown timing {quoted(timing)}, expected one of {TIMINGS}")
        turns.append((answer, timing))
    return turns


class Participant:
    """A participant answering each COMMAND/PROMPT turn; random or scripted."""

    def __init__(self, config: ParticipantConfig | None = None, script: Sequence[Turn] | None = None):
        self.config = config or ParticipantConfig()
        self.script = None if script is None else [_check_turn(t) for t in script]
        self.plan: list[Turn] = []
        self.turn = 0
        self._rng = random.Random(0)
        self._counts: dict[str, int] = {}

    @classmethod
    def scripted(cls, turns: Sequence[Turn] | str, config: ParticipantConfig | None = None
                 ) -> "Participant":
        """A participant that plays `turns`; later turns are silent.

        `turns` is script text, or a list of (answer, timing) pairs or bare answers.
        """
        return cls(config, parse_script(turns) if isinstance(turns, str) else turns)

    def new_session(self, rng: random.Random) -> list[Turn]:
        """Start a session: pick the plan of answers per turn; `rng` drives all later draws."""
        self._rng = rng
        self.turn = 0
        self._counts = {}
        self.plan = list(self.script) if self.script is not None else self._draw_plan(rng)
        return list(self.plan)

    def _draw_plan(self, rng: random.Random) -> list[Turn]:
        c = self.config
        turns = c.max_prompts + 1
        correct = None
        if rng.random() < c.p_success:
            weights = c.correct_turn_weights or [1.0] * turns
            correct = rng.choices(range(turns), weights=weights)[0]
        modes = list(self.config.timing)
        mode_w = [self.config.timing[m] for m in modes]
        plan: list[Turn] = []
        for t in range(turns):
            if correct is not None and t > correct:
                break
            if t == correct:
                answer = "correct"
            else:
                answer = "incorrect" if rng.random() < c.p_incorrect else "silent"
            plan.append((answer, None if answer == "silent" else rng.choices(modes, mode_w)[0]))
        return plan

    def respond(self, label: str, start: float, expected_end: float) -> list[Action]:
        """Responses (0 or 1 transition Action) to a robot action that just started.

        Only COMMAND and PROMPT are answered; each such call consumes one turn.
        """
        if label not in ANSWERED:
            return []
        turn = self.plan[self.turn] if self.turn < len(self.plan) else ("silent", None)
        self.turn += 1
        answer, timing = turn
        if answer == "silent":
            return []
        s, e = self._times(timing, start, expected_end)
        out_label = ANSWER_LABELS[answer]
        k = self._counts.get(out_label, 0)
        self._counts[out_label] = k + 1
        return [Action(out_label, _round(s), _round(e), True, k)]

    def _times(self, timing: str, u_start: float, u_end: float) -> tuple[float, float]:
        c, rng = self.config, self._rng
        dur = rng.uniform(*c.duration)
        if timing == "during":
            room = (u_end - c.during_margin) - (u_start + c.during_lead)
            if room >= c.duration[0]:
                if c.during_finish and rng.random() < c.during_finish:   # no draw when 0
                    dur = min(dur, room + c.during_margin)
                    return u_end - dur, u_end
                dur = min(dur, room)
                end = u_end - c.during_margin - rng.uniform(0.0, room - dur)
                return end - dur, end
            timing = "overlap"  # utterance too short to answer inside it
        if timing == "overlap":
            lead = min(rng.uniform(*c.overlap_lead), max(0.0, (u_end - u_start) - c.during_lead))
            start = u_end - lead
            return start, start + max(dur, lead + c.overlap_tail)
        start = u_end + rng.uniform(*c.after_delay)
        return start, start + dur


def _check_turn(turn: Iterable | str) -> Turn:
    answer, timing = (turn, None) if isinstance(turn, str) else tuple(turn)
    if answer not in ANSWERS:
        raise ValueError(f"unknown answer {quoted(answer)}, expected one of {ANSWERS}")
    if answer == "silent":
        return ("silent", None)
    timing = timing or "after"
    if timing not in TIMINGS:
        raise ValueError(f"unknown timing {quoted(timing)}, expected one of {TIMINGS}")
    return (answer, timing)
