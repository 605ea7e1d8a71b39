"""Counting a stream of text files fast: the statistics of `tcg_bt.learning.statistics.count`,
the findings of `tcg_bt.checks.Checker` and the perception counts, equal to the ones counted a
demonstration at a time, at a fraction of the cost.

Why it is faster: the files of a protocol repeat a few sequences of end-point keys, and
everything that does not depend on the times follows from that sequence (its *plan*,
`tcg_bt.demonstrations.text_format.Plan`): which actions are the robot's, their labels, the nodes and
counters they go to. That is worked out once per order of labels (`_Shape`). Per file only
the times are looked at: the decisions' triggers and relations (one short loop over the
robot actions, `_Counter.decide`), whose outcome (the sequence of decisions, which response
triggered each) is remembered per distinct outcome, and the times themselves go into one
flat array per class of files. A file whose times are spaced (`_PlanNotes`) decides as
every other spaced file of its plan: the loop runs once per plan, and per file only the
gaps between its times are checked. At the end the values (durations, waits, onsets,
gaps) are computed column by column (a column: one end point of every file of a class)
and handed to their totals. Sums are exact (`Total`), so the order in which values are
added does not change them; counts are added up; maxima and minima are taken over the
same values.

Anything unusual in a file goes the way of a demonstration at a time (`Statistics.add`,
`Checker.add`): robot actions that overlap (the checker reports them one by one), responses
close enough to be merged by the perception counts, lines out of time order, YAML files,
files the careful parser reads. The stream itself (`DemonstrationStream.planned`) keeps its
checks and errors, in the same order as iterating it.
"""
from __future__ import annotations

import heapq
from array import array
from bisect import bisect_left
from itertools import compress, repeat
import operator
from operator import lt, sub
from types import SimpleNamespace
from typing import Callable, Iterable, Sequence

from ..checks import Checker
from ..context import END, NONE, TIMEOUT
from ..demonstrations import DemonstrationStream, Planned
from ..demonstrations.text_format import LONG, build_planned as _built, make_action as _make_action, \
    times_getter as _getter
from ..intervals import _BY_SIGNS, POINT
from .statistics import Statistics, Total
from ..model.statistics_schema import MAX_SOURCES


class _Class:
    """The files of a shape whose decisions were triggered alike (per decision with a next
    action, the position among the responses of the one that triggered it, -1: a timeout):
    their values come out of the same columns of times."""

    __slots__ = ("trig", "n", "raw")

    def __init__(self, trig: array):
        self.trig = trig
        self.n = 0                      # its files (made by `finish`)
        self.raw = array("d")           # per file: its start times, then its end times


class _Outcome:
    """One distinct way the decisions of a shape's files came out: the sequence of
    (action, trigger, relation, next), and the class of its files' values."""

    __slots__ = ("seq", "cls", "n")

    def __init__(self, seq: tuple, cls: _Class):
        self.seq, self.cls = seq, cls
        self.n = 0


class _Shape:
    """The files whose actions come in one order of labels, under the stream's transition
    labels: which actions are the robot's, which the responses, and the files' times."""

    __slots__ = ("na", "robot", "obs", "R", "O", "rl", "ol", "nr", "pairs", "n", "outcomes",
                 "classes", "silent", "generic")

    def __init__(self, plan, flags: tuple[bool, ...]):
        self.na = len(flags)
        # (arrays: a long file's shape holds no int object per action)
        self.R = array("q", compress(range(self.na), map(operator.not_, flags)))
        self.O = array("q", compress(range(self.na), flags))
        self.robot = _getter(self.R)
        self.obs = _getter(self.O) if self.O else None
        self.rl = tuple(map(plan.labels.__getitem__, self.R))
        self.ol = tuple(map(plan.labels.__getitem__, self.O))
        self.nr = len(self.R)
        self.pairs = _Pairs(self.ol)
        self.n = 0                      # files counted through this shape (made by `finish`)
        self.outcomes: dict[bytes, _Outcome] = {}
        self.classes: dict[bytes, _Class] = {}
        self.silent = [-1] * self.nr    # the decisions of a file without responses
        self.generic = False            # its files are counted one at a time


class _Pairs:
    """The responses that follow an earlier one of the same label: for each, its position
    among the responses (`later`), the earlier one's (`earlier`) and the label; in arrays."""

    __slots__ = ("later", "earlier", "labels")

    def __init__(self, ol: tuple[str, ...]):
        self.later, self.earlier, self.labels = array("q"), array("q"), []
        last: dict[str, int] = {}
        for k, label in enumerate(ol):
            if label in last:
                self.later.append(k)
                self.earlier.append(last[label])
                self.labels.append(label)
            last[label] = k

    def __bool__(self) -> bool:
        return bool(self.labels)


class _Columns:
    """The columns of a long file's class, each made when asked: column c is
    `raw[offset + c::stride]` (held all at once, they took an array object per action)."""

    __slots__ = ("raw", "offset", "stride")

    def __init__(self, raw: array, offset: int, stride: int):
        self.raw, self.offset, self.stride = raw, offset, stride

    def __getitem__(self, c: int) -> array:
        return self.raw[self.offset + c::self.stride]


class _PlanNotes:
    """What counting remembers of one plan: its shape, how to put its times in the order of
    its lines, and the decisions of its files whose times are *spaced* (in the order of the
    lines, each more than the tolerance after the one before). Every comparison that counting
    makes between two of a file's times (`_Counter.decide`) is then decided by their order,
    which is the plan's: so all these files decide alike, and are decided once."""

    __slots__ = ("shape", "in_line_order", "spaced")

    def __init__(self, plan, shape: _Shape):
        self.shape = shape
        # the times of `starts + ends` as their lines come in the file (the plan's getters
        # applied to the line numbers give each start's and end's line); None for a long
        # plan (met once: its files are decided one by one, without a list of its lines)
        self.in_line_order = None
        if len(plan.labels) <= LONG:
            numbers = range(2 * len(plan.labels))
            lines = plan.starts(numbers) + plan.ends(numbers)
            self.in_line_order = _getter(sorted(range(len(lines)), key=lines.__getitem__))
        self.spaced: tuple | None = None        # (outcome key, robot actions overlap)


class _Counter:
    def __init__(self, stats: Statistics, checker: Checker | None, transitions: set[str]):
        self.stats, self.checker = stats, checker
        self.plans: dict[object, _PlanNotes] = {}          # plan -> what is known of it
        self.by_labels: dict[tuple[str, ...], _Shape] = {}  # the labels in action order -> shape
        self.tol = stats.tolerance
        self.point = stats.relations == "point"
        # the relation of four signs (-1, 0, 1: below -tol, within, above tol), as the number
        # of its name in `names` (point relations: coarsened), at 27 (c_ss + 1) + 9 (c_ee + 1)
        # + 3 (c_se + 1) + c_es + 1: an index is cheaper to make than a tuple to hash. A
        # decision goes into an outcome's key as an int: -1 a timeout without response, the
        # relation's number when the response began before the action, else 32 (j + 1) + it
        # for the j-th response (ints hash faster than tuples, and none is made)
        table = [0] * 81
        self.names: list[str] = []
        for (c_ss, c_ee, c_se, c_es), r in _BY_SIGNS.items():
            r = POINT[r] if self.point else r
            if r not in self.names:
                self.names.append(r)
            table[27 * (c_ss + 1) + 9 * (c_ee + 1) + 3 * (c_se + 1) + c_es + 1] = self.names.index(r)
        assert len(self.names) <= 32
        self.by_signs = tuple(table)
        self.dropout = stats.perception.max_dropout
        self.steps: dict[tuple, tuple] = {}     # the distinct steps of the sequences

    def add(self, plan, flags: tuple[bool, ...], starts: tuple[float, ...], ends: tuple[float, ...],
            source: str) -> bool:
        """Count a planned file (the fields of `Planned`); False (nothing counted) when it
        must go the generic way."""
        notes = self.plans.get(plan)
        if notes is None:
            notes = self._notes(plan, flags)
        shape = notes.shape
        if shape.generic:
            return False
        both = starts + ends
        order = notes.in_line_order
        if order is not None and min(map(sub, (times := order(both))[1:], times)) > self.tol:
            decided = notes.spaced             # decided by the plan's order: see _PlanNotes
            if decided is None:
                decided = notes.spaced = self.decide(shape, starts, ends)
        else:
            decided = self.decide(shape, starts, ends)
        key, overlap = decided
        if overlap and self.checker is not None:
            return False            # robot actions overlap: the checker reports each one
        outcome = shape.outcomes.get(key)
        if outcome is None:
            if self.checker is not None and not shape.outcomes:    # its first file counted
                self._first(plan, source)
            outcome = shape.outcomes[key] = self._outcome(shape, key or shape.silent)
        # (the counts of files of a shape and of a class are made at the end: `finish`)
        outcome.n += 1
        outcome.cls.raw.extend(both)
        return True

    def _notes(self, plan, flags: tuple[bool, ...]) -> _PlanNotes:
        # plans whose actions come in one order of labels (their lines interleave
        # differently) share a shape: counting never reads the occurrence indices
        shape = self.by_labels.get(plan.labels)
        if shape is None:
            shape = self.by_labels[plan.labels] = _Shape(plan, flags)
            # `_perception` takes it that responses merge only when close: so they do, with
            # a positive dropout; else a shape with two responses of a label goes generic
            shape.generic = bool(shape.pairs) and not self.dropout > 0
        notes = _PlanNotes(plan, shape)
        if notes.in_line_order is not None:    # a long plan's notes are not kept: nor its plan
            self.plans[plan] = notes
        return notes

    def decide(self, shape: _Shape, starts: Sequence[float], ends: Sequence[float]
               ) -> tuple[bytes, bool]:
        """The decisions of a file (`Statistics.add`) as an outcome key (see `__init__`: the
        ints in an array's bytes, cheap to hash and 8 bytes a decision), and whether its
        robot actions overlap."""
        tol = self.tol
        rs, re = shape.robot(starts), shape.robot(ends)
        if shape.obs is None:       # no response: every decision a timeout, no relation
            return b"", any(map(lt, rs[1:], map(sub, re, repeat(tol))))
        os_, oe = shape.obs(starts), shape.obs(ends)
        sig = array("q")
        ntol = -tol
        by_signs = self.by_signs
        # what triggered each decision: the latest response to begin before the next robot
        # action began (- tol); for the last robot action, before it ended (+ tol)
        bounds = array("d", map(sub, rs[1:], repeat(tol)))
        bounds.append(re[-1] + tol)
        for a_s, a_e, bound in zip(rs, re, bounds):
            j = bisect_left(os_, bound) - 1
            if j < 0:
                sig.append(-1)
                continue
            ls, le = os_[j], oe[j]
            # relation_of(ls, le, a_s, a_e, tol), written out (tol >= 0 here): the signs
            # of ls - a_s, le - a_e, ls - a_e, le - a_s make the index into `by_signs`
            d = ls - a_s
            i = 54 if d > tol else 0 if d < ntol else 27
            d = le - a_e
            i += 18 if d > tol else 0 if d < ntol else 9
            d = ls - a_e
            i += 6 if d > tol else 0 if d < ntol else 3
            d = le - a_s
            r = by_signs[i + (2 if d > tol else 0 if d < ntol else 1)]
            sig.append(r + 32 * j + 32 if ls >= a_s - tol else r)
        return sig.tobytes(), any(map(lt, rs[1:], map(sub, re, repeat(tol))))

    def _first(self, plan, source: str) -> None:
        """What the checker learns from the first file of a shape (the others add nothing
        new to it but counts): the opening label, where each label first occurs."""
        checker = self.checker
        checker.openers.add(plan.labels[0])
        for label in set(plan.labels) - checker.where.keys():
            checker.where[label] = source

    def _outcome(self, shape: _Shape, key) -> _Outcome:
        if key.__class__ is bytes:
            signs = array("q")
            signs.frombytes(key)
            key = signs
        seq, trig = [], array("q")
        rl, ol = shape.rl, shape.ol
        last_i = shape.nr - 1
        names = self.names
        step = self.steps.setdefault    # one tuple per distinct step (a long file repeats a few)
        for i, s in enumerate(key):     # the decisions as `add` writes them
            if s == -1:
                t, r, j = TIMEOUT, NONE, -1
            elif s < 32:
                t, r, j = TIMEOUT, names[s], -1
            else:
                j = (s >> 5) - 1
                t, r = ol[j], names[s & 31]
            x = (rl[i], t, r, rl[i + 1] if i < last_i else END)
            seq.append(step(x, x))
            if i < last_i:
                trig.append(j)
        seq = tuple(seq)
        if seq not in self.stats.sequences:     # first seen now: the key order of one pass
            self.stats.sequences[seq] = 0
        cls = shape.classes.get(trig_key := trig.tobytes())
        if cls is None:
            cls = shape.classes[trig_key] = _Class(trig)
        return _Outcome(seq, cls)

    def finish(self) -> None:
        """Hand what the shapes gathered to the statistics and the checker, column by
        column (a column: one start or end time of every file of an outcome)."""
        stats, checker = self.stats, self.checker
        nodes = stats.nodes
        self.durations: dict[str, array] = {}      # response label -> durations, for perception
        for shape in self.by_labels.values():
            shape.n = sum(outcome.n for outcome in shape.outcomes.values())
            for cls in shape.classes.values():
                cls.n = len(cls.raw) // (2 * shape.na)
            n, nr, rl = shape.n, shape.nr, shape.rl
            if not n:
                continue
            stats.demonstrations += n
            nodes[rl[0]].start += n
            nodes[rl[-1]].terminal += n
            if nr > stats.longest:
                stats.longest = nr
            if checker is not None:
                for label in rl:
                    checker.counts[label] += n
            for outcome in shape.outcomes.values():
                stats.sequences[outcome.seq] += outcome.n
            for cls in shape.classes.values():
                self._class(shape, cls)
        per = stats.perception
        for label, durations in self.durations.items():
            per.add_durations(label, durations)

    def _class(self, shape: _Shape, cls: _Class) -> None:
        """The values of a class's files, column by column: durations, waits, onsets."""
        nodes, edges, tol = self.stats.nodes, self.stats.edges, self.tol
        rl, na, R, O = shape.rl, shape.na, shape.R, shape.O
        raw, stride = cls.raw, 2 * shape.na
        if na <= LONG:
            starts = [raw[c::stride] for c in range(na)]
            ends = [raw[na + c::stride] for c in range(na)]
        else:       # a long file's: each column made when it is used (one value each)
            starts, ends = _Columns(raw, 0, stride), _Columns(raw, na, stride)
        for i, label in enumerate(rl):
            nodes[label].duration.values.extend(map(sub, ends[R[i]], starts[R[i]]))
        for i, j in enumerate(cls.trig):
            label, nxt = rl[i], rl[i + 1]
            node = nodes[label]
            nxt_s, a_e = starts[R[i + 1]], ends[R[i]]
            gaps = array("d", map(sub, nxt_s, a_e))
            node.gap.values.extend(gaps)
            if j < 0:
                edges[(label, nxt, TIMEOUT)].values.extend(gaps)
                node.timeout.values.extend(gaps)
                continue
            o_s, o_e = starts[O[j]], ends[O[j]]
            edges[(label, nxt, shape.ol[j])].values.extend(map(sub, nxt_s, o_e))
            onsets = array("d", map(sub, o_s, a_e))
            node.triggered += len(onsets)
            top = max(onsets)
            if node.onset is None or top > node.onset:
                node.onset = top
            node.late += sum(map((0.0).__lt__, onsets))
            node.overlapped += sum(map(lt, nxt_s, map(sub, o_e, repeat(tol))))
            if node.decided is not None:    # when the next action was decided on it
                w = node.decided.get(shape.ol[j])
                if w is None:
                    w = node.decided[shape.ol[j]] = Total()
                w.values.extend(map(sub, nxt_s, map(max, a_e, o_s)))
        if O:
            self._perception(shape, cls, starts, ends)

    def _perception(self, shape: _Shape, cls: _Class, starts, ends) -> None:
        """`PerceptionCounts.add` over a class's files: the ones whose responses merge
        nowhere column by column, the others one by one. `starts`, `ends`: column number ->
        that column of the class (each response's column made when it is used)."""
        stats, per = self.stats, self.stats.perception
        O, pairs = shape.O, shape.pairs
        longest = stats.longest_response
        for c in O:
            top = max(map(sub, ends[c], starts[c]))
            if top > longest:
                longest = top
        stats.longest_response = longest
        keep = self._kept_files(shape, cls, starts, ends)       # None: all of them
        if keep is False:
            return

        def kept(values):
            return values if keep is None else array("d", compress(values, keep))

        for c, label in zip(O, shape.ol):
            into = self.durations.get(label)
            if into is None:
                into = self.durations[label] = array("d")
            into.extend(kept(array("d", map(sub, ends[c], starts[c]))))
        for q, p, label in zip(pairs.later, pairs.earlier, pairs.labels):
            gap = min(kept(array("d", map(sub, starts[O[q]], ends[O[p]]))))
            per.same_gap[label] = min(per.same_gap.get(label, float("inf")), gap)
        if per.onsets is not None:
            self._onsets(per, shape, lambda c: kept(starts[c]),
                         cls.n if keep is None else sum(keep))
        prev = ends[O[0]]       # the latest end of the responses before the k-th
        low = per.any_gap
        last = len(O) - 1
        for k in range(1, last + 1):
            # a response that began after all earlier ones ended: its gap to the latest end
            gaps_k = map(sub, starts[O[k]], prev)
            if keep is not None:
                gaps_k = compress(gaps_k, keep)
            low = min(low, min(filter((0.0).__le__, gaps_k), default=low))
            if k < last:
                prev = array("d", map(max, prev, ends[O[k]]))
        per.any_gap = low

    def _kept_files(self, shape: _Shape, cls: _Class, starts, ends) -> list[bool] | None:
        """Which files of a class have responses that merge nowhere (None: all, False:
        none); the others are counted one by one (`_one`)."""
        pairs, O, dropout = shape.pairs, shape.O, self.dropout
        close = None
        for q, p in zip(pairs.later, pairs.earlier):
            gap = array("d", map(sub, starts[O[q]], ends[O[p]]))
            if min(gap) < dropout:
                near = list(map(dropout.__gt__, gap))
                close = near if close is None else list(map(operator.or_, close, near))
        if close is None or True not in close:
            return None
        keep = [not c for c in close]
        for f in compress(range(cls.n), close):
            self._one(shape, cls, f)
        return keep if True in keep else False

    @staticmethod
    def _onsets(per, shape: _Shape, column: Callable[[int], array], n: int) -> None:
        """`PerceptionCounts.add`'s onsets and turns of `n` files of a shape, response column
        by column (`column`: column number -> its kept files' times): each response's onset
        counts since the latest robot action begun at or before it, which is the last robot
        action before it in the plan (the plan's order is the order of the starts, all
        distinct), so one column for every file: linear in the actions of a file, however
        long (it was a scan of every robot action per response)."""
        R = shape.R
        answered: dict[int, int] = {}       # per robot action, the responses it anchors
        for c, label in zip(shape.O, shape.ol):
            i = bisect_left(R, c) - 1
            if i < 0:
                continue
            answered[i] = answered.get(i, 0) + 1
            since = array("d", map(sub, column(c), column(R[i])))
            if not since:
                continue
            key = (shape.rl[i], label)      # `PerceptionCounts.onset` of each, at once
            low, high = min(since), max(since)
            w = per.onsets.get(key)
            if w is None:
                per.onsets[key] = [low, high, len(since)]
            else:
                w[0], w[1], w[2] = min(w[0], low), max(w[1], high), w[2] + len(since)
        if per.turns is not None and n:     # every file answers its robot actions alike
            for i, c in answered.items():
                t = per.turns.setdefault(shape.rl[i], [0, 0])
                t[0] += n
                t[1] += n * (c >= 2)

    def _one(self, shape: _Shape, outcome: _Class, f: int) -> None:
        """One file's responses through `PerceptionCounts.add` (they merge somewhere); its
        actions made as they are read, never all held (a long file has many)."""
        na = shape.na
        times = outcome.raw[f * 2 * na:(f + 1) * 2 * na]
        labels: list = [None] * na
        flags = [False] * na
        for i, label in zip(shape.R, shape.rl):
            labels[i] = label
        for i, label in zip(shape.O, shape.ol):
            labels[i], flags[i] = label, True
        self.stats.perception.add(SimpleNamespace(actions=_Actions(labels, times, flags)))


class _Actions:
    """A file's actions (`Action`s) from its labels, times (starts, then ends) and transition
    marks, made anew each time they are iterated."""

    __slots__ = ("labels", "times", "flags")

    def __init__(self, labels: list[str], times: array, flags: list[bool]):
        self.labels, self.times, self.flags = labels, times, flags

    def __iter__(self):
        na = len(self.labels)
        return map(_make_action, zip(self.labels, self.times[:na], self.times[na:], self.flags,
                                     repeat(0)))


def count_stream(stream: DemonstrationStream, transitions: Iterable[str], tolerance: float,
                 relations: str = "allen", sources: Iterable[str] = (),
                 checker: Checker | None = None) -> Statistics:
    """`count(stream, ...)` (with `checker.add` on each demonstration, as `learn` does),
    the same statistics and findings, counted per plan (see the module docstring)."""
    stats = Statistics(tolerance, relations, set(transitions))
    counter = _Counter(stats, checker, stream.transitions)
    given = set(sources)
    seen: set[str] = set()      # the sources of the demonstrations counted one at a time
    # the files whose plan was seen go straight to counter.add; the others come here (all of
    # them, as Demonstrations, for a tolerance < 0: the relations are written out for >= 0)
    items = stream._pass(True, counter.add) if tolerance >= 0 else iter(stream)
    for item in items:
        if type(item) is Planned:
            if counter.add(*item):
                continue
            item = _built(item.plan, item.starts, item.ends, item.flags, item.source, "")[0]
        if checker is not None:
            checker.add(item)
        stats.add(item)
        if item.source:
            seen.add(item.source)
    # a pass that ended without an error counted every text file: with the others, the sources
    seen.update(stream._text)
    item = None         # the last file (a long one's plan and times) not held while totals are made
    counter.finish()
    stats.sources = heapq.nsmallest(MAX_SOURCES, given or seen)    # sorted()[:MAX_SOURCES]
    return stats


def fast(stream: object, transitions: Iterable[str]) -> bool:
    """Whether `count_stream` applies: a stream read with these very transition labels."""
    return isinstance(stream, DemonstrationStream) and set(transitions) == stream.transitions
