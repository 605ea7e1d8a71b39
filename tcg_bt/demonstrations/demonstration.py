"""One demonstration: the paper's timed actions, and the checks every reader applies to them.

An action is the paper's quartet {l, s_t, e_t, tau}; a demonstration is a named list of
actions, kept sorted by start time. `check_time`, `check_label(s)` and
`checked_demonstration` are what the readers (`text_format`, `yaml_format`, `stream`,
`tcg_bt.ros.bags`) refuse, each as an `InputError` naming the file, the line and the field.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

from ..errors import InputError
from ..limits import MAX_SECONDS

class Action(NamedTuple):
    """One atomic action {l, s_t, e_t, tau}; `index` is its occurrence k in the demonstration.

    A named tuple: immutable, and cheap to make by the hundred thousand.
    """

    label: str
    start: float
    end: float
    transition: bool = False
    index: int = 0

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class Demonstration:
    """A named, validated list of actions, kept sorted by start time (robot actions first on ties)."""

    name: str
    actions: list[Action]
    source: str = ""

    def __post_init__(self) -> None:
        self.actions = sort_actions(self.actions)

    @property
    def robot_actions(self) -> list[Action]:
        return [a for a in self.actions if not a.transition]

    @property
    def transitions(self) -> list[Action]:
        return [a for a in self.actions if a.transition]

    @property
    def start(self) -> float:
        return min(a.start for a in self.actions)

    @property
    def end(self) -> float:
        return max(a.end for a in self.actions)


def sort_actions(actions: Iterable[Action]) -> list[Action]:
    """Sort by start; at equal starts a robot action comes first, so a response that
    starts with a prompt never becomes the node that starts the sequence."""
    return sorted(actions, key=lambda a: (a.start, a.transition, a.end, a.label, a.index))


def reindex(actions: Iterable[Action]) -> list[Action]:
    """Sorted, with each action's `index` renumbered per label in time order (the k of LABEL_k)."""
    counts: dict[str, int] = {}
    out = []
    for a in sort_actions(actions):
        k = counts.get(a.label, 0)
        counts[a.label] = k + 1
        out.append(a._replace(index=k))
    return out


def check_time(value: float, path: str, line: int | None, fld: str) -> float:
    """`value`, a time every reader accepts: finite and within `MAX_SECONDS` of zero."""
    if not math.isfinite(value):
        raise InputError(f"time is {value}, must be a finite number", path, line, fld)
    if not -MAX_SECONDS <= value <= MAX_SECONDS:
        # bounded so that whatever is learned (durations, waits) can be loaded back
        raise InputError(f"time {value!r} is out of range [-{MAX_SECONDS:g}, {MAX_SECONDS:g}] s",
                         path, line, fld)
    return value


START = "START"
RESERVED_ROBOT = ("END", START)     # the model's own markers (context.END, the history's START)
RESERVED_TRANSITION = ("TIMEOUT",)  # the trigger of a timeout (context.TIMEOUT)


def check_label(label: str, transition: bool, path: str | None = None, line: int | None = None,
                fld: str | None = "label") -> None:
    """Refuse a label the model would confuse with its own markers (or an empty one)."""
    if not label:
        raise InputError("empty label", path, line, fld)
    if not transition and label in RESERVED_ROBOT:
        raise InputError(f"robot action {label!r} has a reserved name (END and START are the model's "
                         "own markers): rename it", path, line, fld)
    if transition and label in RESERVED_TRANSITION:
        raise InputError(f"transition {label!r} has a reserved name (TIMEOUT is the trigger of a "
                         "timeout): rename it", path, line, fld)


def check_labels(demos: Sequence[Demonstration], transitions: Iterable[str] = ()) -> None:
    """`check_label` over demonstrations and transition labels; the error names the first file.

    Called by the readers (`read_demonstrations`, `tcg_bt.ros.bags.read_bags`); learning may
    call it too for demonstrations made in code.
    """
    seen: set[tuple[str, bool]] = set()
    for d in demos:
        for a in d.actions:
            key = (a.label, a.transition)
            if key not in seen:
                seen.add(key)
                check_label(a.label, a.transition, d.source or d.name)
    for t in sorted(set(transitions)):
        check_label(t, True, fld="transitions")


def checked_demonstration(name: str, actions: list[Action], transitions: set[str], path: str,
                          line: int | None = None) -> Demonstration:
    """A parsed file's demonstration; an empty one or one without a robot action is refused."""
    if not actions:
        raise InputError("demonstration has no actions", path, line)
    if not any(not a.transition for a in actions):
        raise InputError("demonstration has no non-transition (robot) action; "
                         f"transitions are {sorted(transitions)}", path, line)
    return Demonstration(name=name, actions=actions, source=path)


