"""The authors' text format: one demonstration per file, one end point per line::

    COMMAND_0_s 0.0
    COMMAND_0_e 2.1
    INCORRECT_0_s 3.0
    INCORRECT_0_e 3.6

`LABEL_k_s` / `LABEL_k_e`, where k counts the occurrences of LABEL in the file.
Labels may contain underscores (`P_DQA_0_s`). Blank lines and `#` comments are
ignored. Which labels are transitions is said on the command line.

Files of one protocol repeat a few sequences of keys: a `Plan` is what one sequence says
(made once, remembered), and a well-formed file is read off its plan (`plan_text`,
`build_planned`); anything unusual goes to `parse_text_careful`, which names the line.
`tcg_bt.counting` counts a `Planned` file from its plan without building its actions.
"""
from __future__ import annotations

import functools
import math
import operator
import os
import re
import sys
from array import array
from typing import Callable, Iterable, NamedTuple

from ..errors import InputError
from ..limits import MAX_SECONDS, token
from .demonstration import Action, Demonstration, check_time, checked_demonstration


def parse_text(text: str, path: str, transitions: Iterable[str] = (), name: str | None = None
               ) -> Demonstration:
    """Parse one demonstration in the authors' `LABEL_k_s TIME` format."""
    transitions = transitions if isinstance(transitions, (set, frozenset)) else set(transitions)
    fast = _parse_text_fast(text, path, transitions, name)
    if fast is not None:
        return fast[0]
    return parse_text_careful(text, path, transitions, name)


def parse_text_careful(text: str, path: str, transitions: set[str] | frozenset[str],
                       name: str | None) -> Demonstration:
    """`parse_text` line by line: every error names its line and field."""
    starts: dict[tuple[str, int], tuple[float, int]] = {}
    ends: dict[tuple[str, int], tuple[float, int]] = {}
    isfinite = math.isfinite
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.split("#", 1)[0] if "#" in raw else raw
        parts = line.split()
        if not parts:
            continue
        if len(parts) != 2:
            # the count of fields, not the line: the file may be anything (a symlink to a secret)
            raise InputError(f"expected 'LABEL_k_s TIME' or 'LABEL_k_e TIME', got {len(parts)} "
                             f"field{'s' if len(parts) != 1 else ''}", path, lineno)
        key, value = parts
        pieces = key.rsplit("_", 2)
        if (len(pieces) != 3 or pieces[2] not in ("s", "e") or not pieces[0]
                or not (pieces[1].isascii() and pieces[1].isdigit()) or len(pieces[1]) > 9):
            raise InputError(f"cannot read end point {token(key)}: expected LABEL_k_s or LABEL_k_e",
                             path, lineno, "label")
        try:
            t = float(value)
        except ValueError:
            raise InputError(f"cannot read time {token(value)}", path, lineno, "time") from None
        if not isfinite(t) or not -MAX_SECONDS <= t <= MAX_SECONDS:
            check_time(t, path, lineno, "time")
        ident = (pieces[0], int(pieces[1]))
        table = starts if pieces[2] == "s" else ends
        if ident in table:
            raise InputError(f"duplicate end point {key} (first on line {table[ident][1]})",
                             path, lineno, "label")
        table[ident] = (t, lineno)
    if not starts and not ends:
        raise InputError("empty demonstration file", path)
    actions = []
    for ident, (s, sline) in starts.items():
        if ident not in ends:
            raise InputError(f"start of {ident[0]}_{ident[1]} has no end", path, sline, "label")
        e, eline = ends[ident]
        if e < s:
            raise InputError(f"{ident[0]}_{ident[1]} ends at {e} before it starts at {s}",
                             path, eline, "time")
        actions.append(Action(sys.intern(ident[0]), s, e, ident[0] in transitions, ident[1]))
    for ident, (_, eline) in ends.items():
        if ident not in starts:
            raise InputError(f"end of {ident[0]}_{ident[1]} has no start", path, eline, "label")
    return checked_demonstration(name or stem_of(path), actions, transitions, path)


def stem_of(path: str) -> str:
    """os.path.splitext(os.path.basename(path))[0], without their frames (once per file)."""
    if os.altsep is not None or os.sep != "/":
        return os.path.splitext(os.path.basename(path))[0]
    base = path[path.rfind("/") + 1:]
    dot = base.rfind(".")
    if dot > 0 and base[:dot].lstrip("."):     # as splitext: leading dots never split
        return base[:dot]
    return base


def stems_of(paths: list[str]) -> list[str]:
    """`list(map(stem_of, paths))`, without a frame per file: base names cut at their last
    dot unless only dots come before it (as splitext)."""
    if os.altsep is not None or os.sep != "/":
        return list(map(stem_of, paths))
    bases = [p.rpartition("/")[2] for p in paths]
    return [b if not h.lstrip(".") else h for b, h in zip(bases, [b.rpartition(".")[0] for b in bases])]


class Plan:
    """What a well-formed text file's sequence of end-point keys says, whatever its times:
    the actions in the order of their start lines (label interned, occurrence index), and
    where each one's start and end times are among the file's times. Files of one protocol
    repeat a few sequences of keys, so a plan is made once and read off for each file.
    Compared by identity (a plan is made once per sequence)."""

    __slots__ = ("labels", "indices", "starts", "ends", "keys")

    def __init__(self, labels: tuple[str, ...], indices: tuple[int, ...],
                 starts: Callable[[list[float]], tuple[float, ...]],
                 ends: Callable[[list[float]], tuple[float, ...]], keys: str = ""):
        self.labels, self.indices = labels, indices
        self.starts, self.ends = starts, ends       # times -> start (end) times, in that order
        self.keys = keys                            # its sequence of keys, joined by spaces


PLANS = 4096        # distinct key sequences remembered (a protocol makes a few dozen)
PLAN_KEYS = 20_000  # ... of at most this many keys: a longer file's plan is never met again, and
                    # remembering it would keep a copy of its keys for as long as the process
_plans: dict[str, Plan | None] = {}    # keys joined by spaces (cheaper to hash than a tuple)
make_action = functools.partial(tuple.__new__, Action)     # Action._make without its Python frame


def times_getter(positions: list[int]) -> Callable[[list[float]], tuple[float, ...]]:
    """times -> the tuple of the times at `positions` (an `itemgetter` that always gives a tuple)."""
    if len(positions) == 1:
        i = positions[0]
        return lambda times: (times[i],)
    return operator.itemgetter(*positions)


def _key_parts(key: str) -> tuple[str, str, str] | None:
    """(label, k, s-or-e-or-other) of a `LABEL_k_x` key with a label and k a number of at
    most 9 ASCII digits; None for anything else (the careful parser names it)."""
    pieces = key.rsplit("_", 2)
    if len(pieces) != 3:
        return None
    label, k, which = pieces
    if not label or not k.isascii() or not k.isdigit() or len(k) > 9:
        return None
    return label, k, which


def _plan(keys: str) -> Plan | None:
    """The plan of a sequence of keys (joined by spaces); None when any key is not
    LABEL_k_s / LABEL_k_e, one repeats, or a start has no end (the careful parser then names
    the line)."""
    starts: dict[tuple[str, int], int] = {}
    ends: dict[tuple[str, int], int] = {}
    for pos, key in enumerate(keys.split(" ")):
        pieces = _key_parts(key)
        if pieces is None:
            return None
        label, k, which = pieces
        table = starts if which == "s" else ends if which == "e" else None
        ident = (sys.intern(label), int(k))
        if table is None or ident in table:
            return None
        table[ident] = pos
    if not starts or starts.keys() != ends.keys():
        return None
    return Plan(tuple(label for label, _ in starts), tuple(k for _, k in starts),
                 times_getter(list(starts.values())), times_getter([ends[i] for i in starts]), keys)


def plan_of(keys: str) -> Plan | None:
    """`_plan(keys)`, remembered (at most PLANS sequences)."""
    plan = _plans.get(keys, _plans)
    if plan is _plans:
        plan = _plan(keys)
        if len(keys) > 16 * PLAN_KEYS and keys.count(" ") >= PLAN_KEYS:
            return plan
        if len(_plans) >= PLANS:
            _plans.clear()
        _plans[keys] = plan
    return plan


def plan_text(text: str) -> tuple[Plan, tuple[float, ...], tuple[float, ...]] | None:
    """A well-formed file's plan and its actions' start and end times (in the plan's order);
    None on anything unusual: a comment, an odd count of fields, a key, a time or an end
    before its start that the careful parser must report."""
    if "#" in text:
        return None
    if len(text) > BIG_TEXT:
        return _plan_big_text(text)
    tokens = text.split()
    if len(tokens) % 2 or not tokens:
        return None
    keys = " ".join(tokens[0::2])       # none has a space: split() cut at every whitespace
    plan = _plans.get(keys, _plans)
    if plan is _plans:
        plan = plan_of(keys)
    if plan is None:
        return None
    try:
        times = list(map(float, tokens[1::2]))
    except ValueError:
        return None
    starts, ends = plan.starts(times), plan.ends(times)
    # every time is a start or an end: a NaN fails its `<=`; with none, and every start at
    # most its end, min(starts) and max(ends) are the least and the greatest of the times
    # (an infinity is out of the bounds)
    if not (all(map(operator.le, starts, ends)) and -MAX_SECONDS <= min(starts)
            and max(ends) <= MAX_SECONDS):
        return None
    return plan, starts, ends


BIG_TEXT = 1 << 20     # characters: a longer file is planned token by token (`_plan_big_text`)
_TOKEN = re.compile(r"\S+")     # what str.split() cuts a text into, one at a time


def _plan_big_text(text: str) -> tuple[Plan, tuple[float, ...], tuple[float, ...]] | None:
    """`plan_text` of one long file, token by token: the same plan (up to the spelling of
    its keys), times and None, holding no list of the file's tokens and no copy of its keys
    (a 22 MB file asked for 20 times its size). Such a plan is never remembered."""
    labels: list[str] = []
    indices: list[int] = []
    start_at, end_at = array("q"), array("q")         # the positions of their keys
    starts, ends = array("d"), array("d")
    plan_index: dict[tuple[str, int], int] = {}
    early: dict[tuple[str, int], tuple[int, float]] = {}    # ends met before their starts
    intern = sys.intern
    tokens = _TOKEN.finditer(text)
    pos = 0
    for m in tokens:
        key = m.group()
        value = next(tokens, None)
        if value is None:
            return None
        pieces = _key_parts(key)
        if pieces is None:
            return None
        label, k, which = pieces
        try:
            t = float(value.group())
        except ValueError:
            return None
        ident = (label, int(k))
        if which == "s":
            if ident in plan_index:
                return None
            plan_index[ident] = len(labels)
            labels.append(intern(label))
            indices.append(ident[1])
            start_at.append(pos)
            starts.append(t)
            pos_t = early.pop(ident, None)
            end_at.append(-1 if pos_t is None else pos_t[0])
            ends.append(math.nan if pos_t is None else pos_t[1])
        elif which == "e":
            i = plan_index.get(ident)
            if i is None:
                if ident in early:
                    return None
                early[ident] = (pos, t)
            else:
                if end_at[i] != -1:
                    return None
                end_at[i] = pos
                ends[i] = t
        else:
            return None
        pos += 1
    del plan_index
    if not labels or early or -1 in end_at:
        return None
    if not (all(map(operator.le, starts, ends)) and -MAX_SECONDS <= min(starts)
            and max(ends) <= MAX_SECONDS):
        return None
    spelled = [""] * (2 * len(labels))
    for i, (label, k) in enumerate(zip(labels, indices)):
        spelled[start_at[i]] = f"{label}_{k}_s"
        spelled[end_at[i]] = f"{label}_{k}_e"
    keys = " ".join(spelled)
    del spelled
    plan = Plan(tuple(labels), tuple(indices), _array_getter(start_at), _array_getter(end_at), keys)
    return plan, tuple(starts), tuple(ends)


def _array_getter(positions: array) -> Callable[[list[float]], tuple[float, ...]]:
    """`times_getter` of many positions, kept in an array (8 bytes each, not an int object)."""
    return lambda times: tuple(map(times.__getitem__, positions))


_new = object.__new__


def _parse_text_fast(text: str, path: str, transitions: set[str] | frozenset[str], name: str | None
                     ) -> tuple[Demonstration, Plan | None] | None:
    """The common case of a well-formed file, without line bookkeeping (`plan_text`); None on
    anything unusual, so that the careful parser finds and reports the exact line. With the
    demonstration comes its plan when its actions are in the plan's order (distinct starts
    in the order of the lines), else None."""
    found = plan_text(text)
    if found is None:
        return None
    plan, starts, ends = found
    flags = tuple(map(transitions.__contains__, plan.labels))
    if False not in flags:
        return None
    return build_planned(plan, starts, ends, flags, path, name or stem_of(path))


def build_planned(plan: Plan, starts: tuple[float, ...], ends: tuple[float, ...],
                  flags: tuple[bool, ...], path: str, name: str) -> tuple[Demonstration, Plan | None]:
    """The demonstration of a planned file, and its plan when its actions are in the plan's
    order (else None: sorted as Demonstration sorts)."""
    actions = list(map(make_action, zip(plan.labels, starts, ends, flags, plan.indices)))
    if not all(map(operator.lt, starts, starts[1:])):
        # ties or lines out of time order: sorted as Demonstration sorts
        return Demonstration(name=name, actions=actions, source=path), None
    # already in the order Demonstration sorts into (distinct starts): built without sorting
    demo = _new(Demonstration)
    demo.__dict__.update(name=name, actions=actions, source=path)
    return demo, plan


class Planned(NamedTuple):
    """A well-formed text file as counting takes it, without its Demonstration: its plan,
    its actions' transition marks, start and end times (in the plan's order, which is the
    time order: distinct starts) and its path. `DemonstrationStream.planned` yields these."""

    plan: Plan
    flags: tuple[bool, ...]
    starts: tuple[float, ...]
    ends: tuple[float, ...]
    source: str


def format_text(demo: Demonstration) -> str:
    """Write a demonstration in the authors' text format (inverse of `parse_text`)."""
    counts: dict[str, int] = {}
    points = []
    for a in demo.actions:
        k = counts.get(a.label, 0)
        counts[a.label] = k + 1
        points.append((a.start, 0, f"{a.label}_{k}_s {a.start!r}"))
        points.append((a.end, 1, f"{a.label}_{k}_e {a.end!r}"))
    points.sort(key=lambda p: (p[0], p[1]))
    return "".join(p[2] + "\n" for p in points)

