"""Counting a stream of text files fast: the statistics of `tcg_bt.statistics.count`, the
findings of `tcg_bt.checks.Checker` and the perception counts, equal to the ones counted a
demonstration at a time, at a fraction of the cost.

Why it is faster: the files of a protocol repeat a few sequences of end-point keys, and
everything that does not depend on the times follows from that sequence (its *plan*,
`tcg_bt.demonstrations._Plan`): which actions are the robot's, their labels, the nodes and
counters they go to. That is worked out once per plan (`_Shape`). Per file only the times
are looked at: the decisions' triggers and relations (one short loop over the robot
actions), whose outcome (the sequence of decisions, which edges, which counters) is again
remembered per distinct outcome; the sums' values are kept in flat arrays per plan and
outcome and handed to their totals at the end. Sums are exact (`Total`), so the order in
which values are added does not change them; counts are added up; maxima and minima are
taken over the same values.

Anything unusual in a file goes the way of a demonstration at a time (`Statistics.add`,
`Checker.add`): robot actions that overlap (the checker reports them one by one), responses
close enough to be merged by the perception counts, lines out of time order, YAML files,
files the careful parser reads. The stream itself (`DemonstrationStream.planned`) keeps its
checks and errors, in the same order as iterating it.
"""
from __future__ import annotations

from array import array
from bisect import bisect_left
from itertools import accumulate, repeat
from operator import lt, sub
from typing import Iterable

from .checks import Checker
from .context import END, NONE, TIMEOUT
from .demonstrations import Demonstration, DemonstrationStream, Planned, _built, _getter
from .intervals import POINT, relation_of
from .statistics import MAX_SOURCES, Statistics


class _Outcome:
    """One distinct way the decisions of a plan's files came out: the sequence of
    (action, trigger, relation, next) and, per decision, what it adds to."""

    __slots__ = ("seq", "steps", "n", "gaps", "trig")

    def __init__(self, seq: tuple, steps: list[tuple[str | None, bool, bool]]):
        self.seq = seq
        self.steps = steps          # per decision with a next action: (trigger or None, late, overlapped)
        self.n = 0
        self.gaps = array("d")      # per file: the waits before each next action
        self.trig = array("d")      # per file, per triggered decision: edge wait, onset


class _Shape:
    """A plan under the stream's transition labels: the robot actions and the responses."""

    __slots__ = ("robot", "obs", "rl", "ol", "nr", "n", "durs", "outcomes", "pairs_q", "pairs_p",
                 "pair_labels", "odur", "sgap", "agap", "pn")

    def __init__(self, plan, flags: tuple[bool, ...]):
        r = [i for i, f in enumerate(flags) if not f]
        o = [i for i, f in enumerate(flags) if f]
        self.robot = _getter(r)
        self.obs = _getter(o) if o else None
        self.rl = tuple(plan.labels[i] for i in r)
        self.ol = tuple(plan.labels[i] for i in o)
        self.nr = len(r)
        self.n = 0                      # files counted through this shape
        self.durs = array("d")          # per file, per robot action: its duration
        self.outcomes: dict[tuple, _Outcome] = {}
        # responses after an earlier one of the same label: (this one, the earlier one)
        q, p, labels, last = [], [], [], {}
        for k, label in enumerate(self.ol):
            if label in last:
                q.append(k)
                p.append(last[label])
                labels.append(label)
            last[label] = k
        self.pairs_q = _getter(q) if q else None
        self.pairs_p = _getter(p) if p else None
        self.pair_labels = tuple(labels)
        self.pn = 0                     # files whose responses were counted here
        self.odur = array("d")          # per such file, per response: its duration
        self.sgap = array("d")          # per such file, per pair: the gap between them
        self.agap = array("d")          # per such file, per later response: start - latest end before


class _Counter:
    def __init__(self, stats: Statistics, checker: Checker | None, transitions: set[str]):
        self.stats, self.checker = stats, checker
        self.shapes: dict[object, _Shape] = {}             # plan -> its shape
        self.by_labels: dict[tuple[str, ...], _Shape] = {}  # the labels in action order -> shape
        self.tol = stats.tolerance
        self.point = stats.relations == "point"
        self.dropout = stats.perception.max_dropout

    def add(self, item: Planned) -> bool:
        """Count a planned file; False (nothing counted) when it must go the generic way."""
        shape = self.shapes.get(item.plan)
        if shape is None:
            # plans whose actions come in one order of labels (their lines interleave
            # differently) share a shape: counting never reads the occurrence indices
            shape = self.by_labels.get(item.plan.labels)
            if shape is None:
                shape = self.by_labels[item.plan.labels] = _Shape(item.plan, item.flags)
            self.shapes[item.plan] = shape
        tol = self.tol
        starts, ends = item.starts, item.ends
        rs, re = shape.robot(starts), shape.robot(ends)
        if self.checker is not None and shape.nr > 1 and any(map(lt, rs[1:], map(sub, re, repeat(tol)))):
            return False            # robot actions overlap: the checker reports each one
        if shape.obs is not None:
            os_, oe = shape.obs(starts), shape.obs(ends)
            perceived = shape.pairs_q is None or not any(
                map(lt, map(sub, shape.pairs_q(os_), shape.pairs_p(oe)), repeat(self.dropout)))
            if not perceived and not self.dropout > 0:
                return False
        else:
            os_ = oe = ()
            perceived = True
        # the decisions (`Statistics.add`): trigger and relation of each
        last_i = shape.nr - 1
        sig = []
        trig_vals = []
        point = self.point
        for i in range(shape.nr):
            a_s, a_e = rs[i], re[i]
            if i < last_i:
                ns = rs[i + 1]
                j = bisect_left(os_, ns - tol) - 1
            else:
                j = bisect_left(os_, a_e + tol) - 1
            if j < 0:
                sig.append(-1)
                continue
            ls, le = os_[j], oe[j]
            r = relation_of(ls, le, a_s, a_e, tol)
            if point:
                r = POINT[r]
            if ls >= a_s - tol:
                if i < last_i:
                    onset = ls - a_e
                    trig_vals.append(ns - le)
                    trig_vals.append(onset)
                    sig.append((j, r, onset > 0, ns < le - tol))
                else:
                    sig.append((j, r))
            else:
                sig.append(r)
        key = tuple(sig)
        outcome = shape.outcomes.get(key)
        if outcome is None:
            outcome = shape.outcomes[key] = self._outcome(shape, key)
        if not perceived:
            # responses the perception counts merge: those counted as the generic way does
            self.stats.perception.add(_built(item.plan, starts, ends, item.flags, item.source, "")[0])
        else:
            shape.pn += 1
            if os_:
                shape.odur.extend(map(sub, oe, os_))
                if shape.pairs_q is not None:
                    shape.sgap.extend(map(sub, shape.pairs_q(os_), shape.pairs_p(oe)))
                shape.agap.extend(map(sub, os_[1:], accumulate(oe, max)))
        if self.checker is not None and shape.n == 0:
            self._first(item)
        shape.n += 1
        shape.durs.extend(map(sub, re, rs))
        if os_ and not perceived:
            self.stats.longest_response = max(self.stats.longest_response, max(map(sub, oe, os_)))
        outcome.n += 1
        outcome.gaps.extend(map(sub, rs[1:], re))
        outcome.trig.extend(trig_vals)
        return True

    def _first(self, item: Planned) -> None:
        """What the checker learns from the first file of a shape (the others add nothing
        new to it but counts): the opening label, where each label first occurs."""
        checker = self.checker
        checker.openers.add(item.plan.labels[0])
        for label in set(item.plan.labels) - checker.where.keys():
            checker.where[label] = item.source

    def _outcome(self, shape: _Shape, key: tuple) -> _Outcome:
        seq, steps = [], []
        rl, ol = shape.rl, shape.ol
        last_i = shape.nr - 1
        for i, s in enumerate(key):
            if s == -1:
                t, r, trig = TIMEOUT, NONE, None
            elif isinstance(s, str):
                t, r, trig = TIMEOUT, s, None
            else:
                t, r, trig = ol[s[0]], s[1], ol[s[0]]
            seq.append((rl[i], t, r, rl[i + 1] if i < last_i else END))
            if i < last_i:
                steps.append((trig, s[2], s[3]) if trig is not None else (None, False, False))
        seq = tuple(seq)
        if seq not in self.stats.sequences:     # first seen now: the key order of one pass
            self.stats.sequences[seq] = 0
        return _Outcome(seq, steps)

    def finish(self) -> None:
        """Hand what the shapes gathered to the statistics and the checker."""
        stats, checker = self.stats, self.checker
        nodes, edges = stats.nodes, stats.edges
        per = stats.perception
        for shape in self.by_labels.values():
            n, nr, rl = shape.n, shape.nr, shape.rl
            if not n:
                continue
            stats.demonstrations += n
            nodes[rl[0]].start += n
            nodes[rl[-1]].terminal += n
            for i, label in enumerate(rl):
                nodes[label].duration.values.extend(shape.durs[i::nr])
            if checker is not None:
                for label in rl:
                    checker.counts[label] += n
            for outcome in shape.outcomes.values():
                m = outcome.n
                stats.sequences[outcome.seq] += m
                if nr > stats.longest:
                    stats.longest = nr
                ntrig = sum(1 for trig, _, _ in outcome.steps if trig is not None)
                k = 0
                for i, (trig, late, over) in enumerate(outcome.steps):
                    node = nodes[rl[i]]
                    gaps = outcome.gaps[i::nr - 1]
                    node.gap.values.extend(gaps)
                    if trig is None:
                        edges[(rl[i], rl[i + 1], TIMEOUT)].values.extend(gaps)
                        node.timeout.values.extend(gaps)
                        continue
                    edges[(rl[i], rl[i + 1], trig)].values.extend(outcome.trig[2 * k::2 * ntrig])
                    onset = max(outcome.trig[2 * k + 1::2 * ntrig])
                    if node.onset is None or onset > node.onset:
                        node.onset = onset
                    node.triggered += m
                    if late:
                        node.late += m
                    if over:
                        node.overlapped += m
                    k += 1
            if shape.pn and shape.ol:
                self._perception(shape)

    def _perception(self, shape: _Shape) -> None:
        """`PerceptionCounts.add` over the files of a shape whose responses merge nowhere."""
        per, stats = self.stats.perception, self.stats
        no = len(shape.ol)
        stats.longest_response = max(stats.longest_response, max(shape.odur))
        for k, label in enumerate(shape.ol):
            per.add_durations(label, shape.odur[k::no])
        for k, label in enumerate(shape.pair_labels):
            gap = min(shape.sgap[k::len(shape.pair_labels)])
            per.same_gap[label] = min(per.same_gap.get(label, float("inf")), gap)
        gaps = [g for g in shape.agap if g >= 0]
        if gaps:
            per.any_gap = min(per.any_gap, min(gaps))


def count_stream(stream: DemonstrationStream, transitions: Iterable[str], tolerance: float,
                 relations: str = "allen", sources: Iterable[str] = (),
                 checker: Checker | None = None) -> Statistics:
    """`count(stream, ...)` (with `checker.add` on each demonstration, as `learn` does),
    the same statistics and findings, counted per plan (see the module docstring)."""
    stats = Statistics(tolerance, relations, set(transitions))
    counter = _Counter(stats, checker, stream.transitions)
    given = set(sources)
    seen: set[str] = set()
    for item in stream.planned():
        if type(item) is Planned:
            seen.add(item.source)
            if counter.add(item):
                continue
            item = _built(item.plan, item.starts, item.ends, item.flags, item.source, "")[0]
        if checker is not None:
            checker.add(item)
        stats.add(item)
        if item.source:
            seen.add(item.source)
    counter.finish()
    stats.sources = sorted(given or seen)[:MAX_SOURCES]
    return stats


def fast(stream: object, transitions: Iterable[str]) -> bool:
    """Whether `count_stream` applies: a stream read with these very transition labels."""
    return isinstance(stream, DemonstrationStream) and set(transitions) == stream.transitions
