"""Learning-time checks: the mistakes a new user makes, said out loud instead of learned.

A training set can be wrong in ways that still learn a model: a declared transition that
nobody performed yet (five demonstrations in which nobody answered incorrectly: fine, but
say so), a label spelled differently in one file (`correct` for `CORRECT`), or human
actions learned as robot nodes because `--transitions` was forgotten (robot actions that
overlap each other, negative waits). `check` finds these; `learn` emits each finding as a
`LearningWarning` and the command line prints them (`--strict` makes them exit 2).

What a valid set did not cover is said too, from the learned model (`coverage`): a response
seen after some robot actions and never heard after others ("PAIN after SHOW: never seen;
it will be discarded there"). These are `CoverageWarning`s: printed, listed by `tcg-bt show`,
but not counted by `--strict` (a set in which nobody was hurt during SHOW is not a mistake;
a safety response belongs in a tree branch before the TCG selector).
"""
from __future__ import annotations

import warnings
from collections import Counter
from dataclasses import dataclass
from typing import Iterable

from .demonstrations import Demonstration
from .model import unheard


class LearningWarning(UserWarning):
    """A suspicious training set: learning goes on, the user is told."""


class CoverageWarning(LearningWarning):
    """What a valid training set did not cover (`coverage`): told, not counted by `--strict`."""


@dataclass(frozen=True)
class Finding:
    message: str
    source: str = ""

    def __str__(self) -> str:
        return f"{self.source}: {self.message}" if self.source else self.message


def spelling(label: str) -> str:
    """A label as compared for near-misses: case, underscores, dashes and spaces ignored."""
    return "".join(ch for ch in label.lower() if ch not in "_- ")


class Checker:
    """The checks over a stream of demonstrations, one at a time (learning does not hold the
    set in memory for them)."""

    def __init__(self, transitions: Iterable[str], tol: float = 0.05, limit: int = 3):
        self.trans = set(transitions)
        self.tol, self.limit = tol, limit
        self.where: dict[str, str] = {}        # label -> the first file it occurs in
        self.counts: Counter = Counter()       # robot actions per label
        self.overlaps = 0
        self.negative: Counter = Counter()
        self.overlapping: Counter = Counter()
        self.openers: set[str] = set()         # labels that begin a demonstration
        self.shown: list[Finding] = []

    def add(self, d: Demonstration) -> None:
        trans, tol, where = self.trans, self.tol, self.where
        if d.actions:
            self.openers.add(d.actions[0].label)
        for label in {a.label for a in d.actions} - where.keys():
            where[label] = d.source or d.name
        prev = None
        for b in d.actions:
            if b.label in trans:
                continue
            self.counts[b.label] += 1
            a, prev = prev, b
            if a is not None and b.start < a.end - tol:
                self.overlaps += 1
                self.overlapping[a.label] += 1
                self.overlapping[b.label] += 1
                self.negative[a.label] += 1
                if self.overlaps <= self.limit:
                    self.shown.append(Finding(f"robot actions overlap: {a.label} ({a.start:g}-"
                                              f"{a.end:g}) and {b.label} ({b.start:g}-{b.end:g})",
                                              d.source or d.name))

    def findings(self) -> list[Finding]:
        trans, where, counts = self.trans, self.where, self.counts
        out = [Finding(f"transition {label!r} is declared but never occurs in the demonstrations "
                       f"(learning anyway: it will be discarded when observed)")
               for label in sorted(trans - where.keys())]
        out += self.shown
        by_spelling = {spelling(t): t for t in trans}
        for label in sorted(where.keys() - trans):
            twin = by_spelling.get(spelling(label))
            if twin is not None:
                out.append(Finding(f"label {label!r} differs from transition {twin!r} only by case "
                                   f"or underscores: it is learned as a robot action", where[label]))
        if self.overlaps > self.limit:
            out.append(Finding(f"robot actions overlap in {self.overlaps} places in all"))
        for label in sorted(self.negative):
            if 2 * self.negative[label] > counts[label]:
                out.append(Finding(f"the next robot action usually starts before {label} ends "
                                   f"(negative waits in {self.negative[label]} of {counts[label]})"))
        if self.overlaps and not trans:
            # a label that begins a demonstration is the robot's; the others that overlap are
            # candidates, the most often overlapping (for how often they occur) first
            likely = sorted((lab for lab in self.overlapping if lab not in self.openers),
                            key=lambda lab: (-self.overlapping[lab] / counts[lab], lab))[:8]
            if likely:
                out.append(Finding("no transition labels were given, yet robot actions overlap: "
                                   "human responses may have been learned as robot actions; likely "
                                   f"transitions: {', '.join(likely)} (give them with --transitions)"))
        return out


def check(demos: Iterable[Demonstration], transitions: Iterable[str], tol: float = 0.05,
          limit: int = 3) -> list[Finding]:
    """Everything suspicious about a training set; an empty list when nothing is."""
    checker = Checker(transitions, tol, limit)
    for d in demos:
        checker.add(d)
    return checker.findings()


def warn(findings: Iterable[Finding]) -> None:
    for f in findings:
        warnings.warn(str(f), LearningWarning, stacklevel=3)


def coverage(model) -> list[Finding]:
    """One finding per transition label of `unheard`: after which actions it was never seen."""
    return [Finding(f"{label} after {', '.join(actions)}: never seen; it will be discarded there "
                    f"(a safety response belongs in a tree branch before the TCG selector)")
            for label, actions in unheard(model).items()]


def warn_coverage(model) -> None:
    """Emit `coverage(model)` as `CoverageWarning`s (a `LearningWarning` kind)."""
    for f in coverage(model):
        warnings.warn(str(f), CoverageWarning, stacklevel=3)
