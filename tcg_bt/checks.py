"""Learning-time checks: the mistakes a new user makes, said out loud instead of learned.

A training set can be wrong in ways that still learn a model: a declared transition that
nobody performed yet (five demonstrations in which nobody answered incorrectly: fine, but
say so), a label spelled differently in one file (`correct` for `CORRECT`), or human
actions learned as robot nodes because `--transitions` was forgotten (robot actions that
overlap each other, negative waits). `check` finds these; `learn` emits each finding as a
`LearningWarning` and the command line prints them (`--strict` makes them exit 2).
"""
from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass
from typing import Iterable, Sequence

from .demonstrations import Demonstration


class LearningWarning(UserWarning):
    """A suspicious training set: learning goes on, the user is told."""


@dataclass(frozen=True)
class Finding:
    message: str
    source: str = ""

    def __str__(self) -> str:
        return f"{self.source}: {self.message}" if self.source else self.message


def spelling(label: str) -> str:
    """A label as compared for near-misses: case, underscores, dashes and spaces ignored."""
    return "".join(ch for ch in label.lower() if ch not in "_- ")


def check(demos: Sequence[Demonstration], transitions: Iterable[str], tol: float = 0.05,
          limit: int = 3) -> list[Finding]:
    """Everything suspicious about a training set; an empty list when nothing is."""
    trans = set(transitions)
    out: list[Finding] = []
    where: dict[str, str] = {}
    counts: Counter = Counter()          # robot actions per label
    overlaps = 0
    negative: Counter = Counter()
    overlapping_labels: Counter = Counter()
    for d in demos:
        labels = {a.label for a in d.actions}
        for label in labels - where.keys():
            where[label] = d.source or d.name
        prev = None
        for b in d.actions:
            if b.label in trans:
                continue
            counts[b.label] += 1
            a, prev = prev, b
            if a is not None and b.start < a.end - tol:
                overlaps += 1
                overlapping_labels[a.label] += 1
                overlapping_labels[b.label] += 1
                negative[a.label] += 1
                if overlaps <= limit:
                    out.append(Finding(f"robot actions overlap: {a.label} ({a.start:g}-{a.end:g}) "
                                       f"and {b.label} ({b.start:g}-{b.end:g})", d.source or d.name))
    for label in sorted(trans - where.keys()):
        out.insert(0, Finding(f"transition {label!r} is declared but never occurs in the "
                              f"demonstrations (learning anyway: it will be discarded when observed)"))
    by_spelling = {spelling(t): t for t in trans}
    for label in sorted(where.keys() - trans):
        twin = by_spelling.get(spelling(label))
        if twin is not None:
            out.append(Finding(f"label {label!r} differs from transition {twin!r} only by case or "
                               f"underscores: it is learned as a robot action", where[label]))
    if overlaps > limit:
        out.append(Finding(f"robot actions overlap in {overlaps} places in all"))
    for label in sorted(negative):
        if 2 * negative[label] > counts[label]:
            out.append(Finding(f"the next robot action usually starts before {label} ends "
                               f"(negative waits in {negative[label]} of {counts[label]})"))
    if overlaps and not trans:
        # a label that begins a demonstration is the robot's; the others that overlap are
        # candidates, the most often overlapping (for how often they occur) first
        openers = {d.actions[0].label for d in demos if d.actions}
        likely = sorted((lab for lab in overlapping_labels if lab not in openers),
                        key=lambda lab: (-overlapping_labels[lab] / counts[lab], lab))[:8]
        if likely:
            out.append(Finding("no transition labels were given, yet robot actions overlap: human "
                               "responses may have been learned as robot actions; likely "
                               f"transitions: {', '.join(likely)} (give them with --transitions)"))
    return out


def warn(findings: Iterable[Finding]) -> None:
    for f in findings:
        warnings.warn(str(f), LearningWarning, stacklevel=3)
