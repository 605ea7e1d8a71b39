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
`tcg_bt.learning.plan_counting` counts a `Planned` file from its plan without building its actions.
"""
from __future__ import annotations

import functools
import math
import operator
import os
import re
import sys
from array import array
from typing import Callable, Iterable, NamedTuple, Sequence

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

    __slots__ = ("labels", "indices", "starts", "ends", "_keys")

    def __init__(self, labels: tuple[str, ...], indices: Sequence[int],
                 starts: Callable[[list[float]], Sequence[float]],
                 ends: Callable[[list[float]], Sequence[float]],
                 keys: str | Callable[[], str] = ""):
        self.labels, self.indices = labels, indices
        self.starts, self.ends = starts, ends       # times -> start (end) times, in that order
        self._keys = keys       # its keys joined by spaces, or what spells them (a long file's)

    @property
    def keys(self) -> str:
        """Its sequence of keys, joined by spaces (a long file's spelled when asked, not kept)."""
        keys = self._keys
        return keys if keys.__class__ is str else keys()


PLANS = 4096        # distinct key sequences remembered (a protocol makes a few dozen)
PLAN_KEYS = 20_000  # ... of at most this many keys: a longer file's plan is never met again, and
                    # remembering it would keep a copy of its keys for as long as the process
_plans: dict[str, Plan | None] = {}    # keys joined by spaces (cheaper to hash than a tuple)
make_action = functools.partial(tuple.__new__, Action)     # Action._make without its Python frame


LONG = 256     # positions beyond which a getter gives its times in an array (8 bytes each)


def times_getter(positions: Sequence[int]) -> Callable[[Sequence[float]], Sequence[float]]:
    """times -> the times at `positions`: a tuple (an `itemgetter` that always gives a tuple),
    or for more than `LONG` positions an array (no float object per time: a long file's)."""
    if len(positions) > LONG:
        return _array_getter(positions if isinstance(positions, array) else array("q", positions))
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


class _BigPlan:
    """What `_plan_big_text` gathers of one long file, in arrays (8 bytes a value, no object
    per action): the labels in the order of their starts, their occurrence indices, the
    positions of their start and end keys, their times. `at` finds an action by its label and
    index: per label, the actions of indices 0, 1, 2 ... in that order in an array (what a
    well-formed file holds), any other in `odd`."""

    __slots__ = ("labels", "indices", "start_at", "end_at", "starts", "ends", "by_label", "odd",
                 "early")

    def __init__(self) -> None:
        self.labels: list[str] = []
        self.indices, self.start_at, self.end_at = array("q"), array("q"), array("q")
        self.starts, self.ends = array("d"), array("d")
        self.by_label: dict[str, array] = {}            # label -> action of index k, in order
        self.odd: dict[tuple[str, int], int] = {}       # (label, k) -> action, out of order
        self.early: dict[tuple[str, int], tuple[int, float]] = {}   # ends met before their starts

    def at(self, label: str, k: int) -> int:
        """The action of `label` and index `k`, -1 when none began yet."""
        run = self.by_label.get(label)
        if run is not None and k < len(run):
            return run[k]
        return self.odd.get((label, k), -1)

    def start(self, label: str, k: int, pos: int, t: float) -> bool:
        """A start key at token pair `pos`; False when that action began already."""
        if self.at(label, k) >= 0:
            return False
        i = len(self.labels)
        run = self.by_label.get(label)
        if run is None:
            run = self.by_label[label] = array("q")
        if k == len(run):
            run.append(i)
        else:
            self.odd[(label, k)] = i
        self.labels.append(sys.intern(label))
        self.indices.append(k)
        self.start_at.append(pos)
        self.starts.append(t)
        pos_t = self.early.pop((label, k), None)
        self.end_at.append(-1 if pos_t is None else pos_t[0])
        self.ends.append(math.nan if pos_t is None else pos_t[1])
        return True

    def end(self, label: str, k: int, pos: int, t: float) -> bool:
        """An end key at token pair `pos`; False when that action ended already."""
        i = self.at(label, k)
        if i < 0:
            if (label, k) in self.early:
                return False
            self.early[(label, k)] = (pos, t)
        else:
            if self.end_at[i] != -1:
                return False
            self.end_at[i] = pos
            self.ends[i] = t
        return True


def _plan_big_text(text: str) -> tuple[Plan, array, array] | None:
    """`plan_text` of one long file, token by token: the same plan (up to the spelling of
    its keys, made only when asked), times (in arrays) and None, holding no list of the
    file's tokens, no copy of its keys and no object per action (a 22 MB file asked for 20
    times its size). Such a plan is never remembered."""
    big = _BigPlan()
    tokens = _TOKEN.finditer(text)
    pos = 0
    for m in tokens:
        value = next(tokens, None)
        pieces = _key_parts(m.group()) if value is not None else None
        if pieces is None:
            return None
        label, k, which = pieces
        try:
            t = float(value.group())
        except ValueError:
            return None
        if which == "s":
            if not big.start(label, int(k), pos, t):
                return None
        elif which != "e" or not big.end(label, int(k), pos, t):
            return None
        pos += 1
    starts, ends = big.starts, big.ends
    if not big.labels or big.early or -1 in big.end_at:
        return None
    if not (all(map(operator.le, starts, ends)) and -MAX_SECONDS <= min(starts)
            and max(ends) <= MAX_SECONDS):
        return None
    labels, indices, start_at, end_at = tuple(big.labels), big.indices, big.start_at, big.end_at
    del big

    def keys() -> str:
        spelled = [""] * (2 * len(labels))
        for i, (label, k) in enumerate(zip(labels, indices)):
            spelled[start_at[i]] = f"{label}_{k}_s"
            spelled[end_at[i]] = f"{label}_{k}_e"
        return " ".join(spelled)
    plan = Plan(labels, indices, times_getter(start_at), times_getter(end_at), keys)
    return plan, starts, ends


def _array_getter(positions: array) -> Callable[[list[float]], array]:
    """`times_getter` of many positions, kept in an array (8 bytes each, not an int object);
    the times it gives are an array too."""
    return lambda times: array("d", map(times.__getitem__, positions))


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

