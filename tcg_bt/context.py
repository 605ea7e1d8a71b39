"""The temporal context of a decision, computed the same way when learning and when acting.

A decision is taken after robot action i has ended: pick the next robot action
(or END). Its context is a handful of features, each a string:

- ``L``: the label of action i (the current node);
- ``T``: the trigger, the latest valid transition observation that began during
  or after action i, or ``TIMEOUT``;
- ``R``: the Allen relation of the latest transition observation (whenever it
  began) to action i, or ``none``: this is where intervals decide;
- ``K``: the occurrence index of action i among the actions of its role group
  (actions that are alternatives at one decision share a counter, so that "the
  sixth placement ends the session" holds whatever mix of placements it was);
- ``H``: the previous step, ``LABEL/TRIGGER`` (the n-gram's history).

Learning chooses, per role group, the smallest subset of these that makes the
training decisions unambiguous; the chosen subset is the n-gram order.
"""
from __future__ import annotations

import math
from bisect import bisect_left
from typing import Callable, Iterator, NamedTuple, Sequence

from .intervals import POINT, relation

FEATURES = ("L", "T", "R", "K", "H")
# Back-off drops the occurrence index first, then history, then the relation...
BACKOFF_ORDER = ("K", "H", "R", "T", "L")
# Between contexts that predict equally well: the features that do not depend on timing
# first (counting is how protocols bound repetition; a relation moves with every jitter of
# perception), history last. Learning's model selection and the policy's back-off use it.
PREFERENCE = ("L", "T", "K", "R", "H")
TIMEOUT = "TIMEOUT"
END = "END"
NONE = "none"


class Span(NamedTuple):
    """A timed interval with a label; `end` is math.inf while it is still going on."""

    label: str
    start: float
    end: float = math.inf


def trigger_of(node: Span, observations: Sequence[Span], before: float, tol: float,
               valid: Callable[[str], bool] | None = None) -> Span | None:
    """The latest observation that began in [node.start - tol, before) and is a valid trigger."""
    best = None
    lo = node.start - tol
    for o in observations:
        if lo <= o.start < before and (valid is None or valid(o.label)):
            if best is None or o.start >= best.start:
                best = o
    return best


def latest_of(observations: Sequence[Span], before: float) -> Span | None:
    best = None
    for o in observations:
        if o.start < before and (best is None or o.start >= best.start):
            best = o
    return best


def trigger_and_relation(node: Span, trig: Span | None, last: Span | None, tol: float,
                         relations: str = "allen") -> tuple[str, str]:
    """The `T` and `R` features from the trigger and the latest observation."""
    if last is None:
        rel = NONE
    else:
        rel = relation((last.start, last.end), (node.start, node.end), tol)
        if relations == "point":
            rel = POINT[rel]
    return (trig.label if trig is not None else TIMEOUT), rel


def context(node: Span, occurrence: int, previous: str, observations: Sequence[Span],
            before: float, tol: float, relations: str = "allen",
            valid: Callable[[str], bool] | None = None) -> dict[str, str]:
    """The feature values of the decision after `node` (see the module docstring)."""
    trig = trigger_of(node, observations, before, tol, valid)
    last = latest_of(observations, before)
    t, r = trigger_and_relation(node, trig, last, tol, relations)
    return {"L": node.label, "T": t, "R": r, "K": str(occurrence), "H": previous}


def step_token(label: str, trigger: str) -> str:
    """How a step appears as history (`H`) for the next decision."""
    return f"{label}/{trigger}"


class Step(NamedTuple):
    """One recorded decision: after `action`, `next` (None: the session ended), with the
    trigger (`T`: a response label or TIMEOUT) and relation (`R`) learning sees."""

    action: Span
    next: Span | None
    trigger: Span | None
    T: str
    R: str


def recorded_steps(robot: Sequence[Span], observations: Sequence[Span], tol: float,
                   relations: str = "allen") -> Iterator[Step]:
    """The decisions of a demonstration as learning reads them, linear in its length.

    Both lists are sorted by start. The decision after robot action `a` sees the responses
    begun before the next action (for the ending: before `a` ended, as the recording does not
    say when it was decided); the latest of them triggers when it began during or after `a`.
    """
    starts = [o.start for o in observations]
    last_i = len(robot) - 1
    for i, a in enumerate(robot):
        nxt = robot[i + 1] if i < last_i else None
        before = nxt.start - tol if nxt is not None else a.end + tol
        j = bisect_left(starts, before) - 1
        last = observations[j] if j >= 0 else None
        trig = last if last is not None and last.start >= a.start - tol else None
        t, r = trigger_and_relation(a, trig, last, tol, relations)
        yield Step(a, nxt, trig, t, r)
