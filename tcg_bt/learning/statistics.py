"""What learning counts: the sufficient statistics of a TCG, which merge.

Learning is two steps: `count` reads demonstrations into `Statistics` (sums, counts
and each distinct sequence of decisions with how often it occurred), and
`tcg_bt.learning.fit` turns statistics into a model. Statistics of two sets merge
by adding them, so a model that keeps its statistics (`tcg-bt learn --update`) can
take new demonstrations without the old files, and shards counted apart (`--jobs`,
or machines of a cluster) merge into exactly the model of one pass over everything:
sums are kept exact (fractions), everything else is counts, maxima and sets.

The decisions are the reference's (`tcg_bt.context.recorded_steps`); a block kept in a model
is checked by `tcg_bt.model.statistics_schema`, and a recording made through perception is
also kept as its `turns` (`tcg_bt.learning.turns`).
"""
from __future__ import annotations

import heapq
import math
from array import array
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterable

from ..context import END, Step, recorded_steps
from ..demonstrations import Action, Demonstration
from ..errors import InputError, ModelError
from ..model.statistics_schema import MAX_SOURCES, check_statistics
from ..perception import PerceptionCounts
from .turns import read_turns, turns_of

# A recorded decision as counted: (action, trigger T, relation R, next action or END); a
# demonstration's decisions, as a tuple of these, are a key of `Statistics.sequences`.
StepKey = tuple[str, str, str, str]

__all__ = ["NodeStats", "Statistics", "StepKey", "Total", "count"]


class Total:
    """A sum of floats and how many: fast to add to, exact once merged or stored."""

    __slots__ = ("values", "exact", "_n")

    def __init__(self, exact: Fraction | None = None, n: int = 0):
        # added since the last exact sum (appended to directly): doubles, 8 bytes each
        self.values = array("d")
        self.exact = exact
        self._n = n

    @property
    def n(self) -> int:
        return self._n + len(self.values)

    def add(self, x: float) -> None:
        self.values.append(x)

    def total(self) -> float:
        """The correctly rounded sum (what math.fsum gives over every value)."""
        if self.exact is None:
            return math.fsum(self.values)
        return float(self.exact + sum(map(Fraction, self.values), Fraction(0)))

    def mean(self, default: float = 0.0) -> float:
        return self.total() / self.n if self.n else default

    def exactly(self) -> Fraction:
        self.exact = (self.exact or Fraction(0)) + sum(map(Fraction, self.values), Fraction(0))
        self._n += len(self.values)
        self.values = array("d")
        return self.exact

    def merged(self, other: "Total") -> "Total":
        return Total(self.exactly() + other.exactly(), self.n + other.n)

    def to_list(self) -> list:
        f = self.exactly()
        return [f"{f.numerator}/{f.denominator}", self.n]

    @classmethod
    def from_list(cls, v: Any, where: str) -> "Total":
        try:
            text, n = v
            num, den = str(text).split("/")
            if len(num) > 5000 or len(den) > 5000 or int(n) < 0:
                raise ValueError
            return cls(Fraction(int(num), int(den)), int(n))
        except (TypeError, ValueError, ZeroDivisionError):
            raise ModelError("expected [\"NUM/DEN\", count]", field=where) from None


@dataclass
class NodeStats:
    duration: Total = field(default_factory=Total)
    timeout: Total = field(default_factory=Total)   # waits before a timeout transition
    gap: Total = field(default_factory=Total)       # waits before any next action
    start: int = 0
    terminal: int = 0
    overlapped: int = 0     # the next action began while its trigger was still going on
    triggered: int = 0
    late: int = 0           # responses that began after the action ended
    onset: float | None = None   # the latest a response began after the action ended
    # per trigger, the waits from its onset (or the action's end, when later) to the next
    # action: when the demonstrator decided on a response (`Node.decides`); None: counted
    # before these were (a block kept without them), so unknown
    decided: dict[str, Total] | None = field(default_factory=dict)

    def count_trigger(self, action: Action, nxt: Action, trig: Action, tol: float) -> None:
        """A decision after `action` triggered by `trig` (a response), `nxt` the action taken:
        when the response began against the action's end, and whether `nxt` overlapped it."""
        self.triggered += 1
        onset = trig.start - action.end
        if self.onset is None or onset > self.onset:
            self.onset = onset
        if onset > 0:
            self.late += 1
        if nxt.start < trig.end - tol:
            self.overlapped += 1
        if self.decided is not None:
            w = self.decided.get(trig.label)
            if w is None:
                w = self.decided[trig.label] = Total()
            w.values.append(nxt.start - max(action.end, trig.start))

    @classmethod
    def from_dict(cls, nd: Any, where: str) -> "NodeStats":
        """A node's kept counts (checked by `check_statistics`)."""
        onset = nd.get("onset")
        decided = nd.get("decided")
        return cls(Total.from_list(nd["duration"], f"{where}.duration"),
                   Total.from_list(nd["timeout"], f"{where}.timeout"),
                   Total.from_list(nd["gap"], f"{where}.gap"), int(nd["start"]),
                   int(nd["terminal"]), int(nd["overlapped"]), int(nd["triggered"]),
                   int(nd["late"]), None if onset is None else float(onset),
                   None if decided is None else
                   {str(t): Total.from_list(v, f"{where}.decided.{t}") for t, v in decided.items()})

    def merged(self, o: "NodeStats") -> "NodeStats":
        onsets = [x for x in (self.onset, o.onset) if x is not None]
        decided = None
        if self.decided is not None and o.decided is not None:      # else unknown
            decided = {t: self.decided.get(t, Total()).merged(o.decided.get(t, Total()))
                       for t in sorted(set(self.decided) | set(o.decided))}
        return NodeStats(self.duration.merged(o.duration), self.timeout.merged(o.timeout),
                         self.gap.merged(o.gap), self.start + o.start, self.terminal + o.terminal,
                         self.overlapped + o.overlapped, self.triggered + o.triggered,
                         self.late + o.late, max(onsets) if onsets else None, decided)

    def decided_dict(self) -> dict[str, Any]:
        """What `to_dict` keeps of `decided`: nothing when unknown."""
        if self.decided is None:
            return {}
        return {"decided": {t: w.to_list() for t, w in sorted(self.decided.items())}}


@dataclass
class Statistics:
    tolerance: float
    relations: str
    transitions: set[str] = field(default_factory=set)
    demonstrations: int = 0
    longest: int = 0                # most decisions in one demonstration
    longest_response: float = 0.0
    sources: list[str] = field(default_factory=list)
    nodes: dict[str, NodeStats] = field(default_factory=lambda: defaultdict(NodeStats))
    edges: dict[tuple[str, str, str], Total] = field(default_factory=lambda: defaultdict(Total))
    sequences: Counter = field(default_factory=Counter)   # tuple[StepKey, ...] -> demonstrations
    perception: PerceptionCounts = field(default_factory=PerceptionCounts)   # tcg_bt.perception
    # counted `perceived` (recordings made through a recogniser): per distinct demonstration,
    # each decision with every detection that could have triggered it (`turns.Turn`), so that
    # `fit` can tell the fragments the teacher ignored and count the TCG from what the
    # filter keeps; None: not counted so
    turns: Counter | None = None
    clean: PerceptionCounts | None = None   # durations of clean recordings (--perception-from)
    clean_sequences: Counter = field(default_factory=Counter)   # ... and their decisions

    def add(self, demo: Demonstration) -> None:
        """Count one demonstration (linear in its length): its decisions as
        `tcg_bt.context.recorded_steps` reads them, each counted into its node and edge."""
        robot = [a for a in demo.actions if not a.transition]
        obs = [a for a in demo.actions if a.transition]
        if not robot:
            raise InputError("demonstration has no non-transition (robot) action",
                             demo.source or demo.name)
        nodes = self.nodes
        self.perception.add(demo)
        self.demonstrations += 1
        nodes[robot[0].label].start += 1
        nodes[robot[-1].label].terminal += 1
        if obs:
            longest = max([o.end - o.start for o in obs])
            if longest > self.longest_response:
                self.longest_response = longest
        tol = self.tolerance
        seq = tuple([self._count_step(step, tol)
                     for step in recorded_steps(robot, obs, tol, self.relations)])
        self.sequences[seq] += 1
        if len(seq) > self.longest:
            self.longest = len(seq)
        if self.turns is not None:
            self.turns[turns_of(robot, obs, tol, self.relations == "point",
                                self.perception.max_dropout)] += 1

    def _count_step(self, step: Step, tol: float) -> StepKey:
        """Count one decision into its node (duration, wait, trigger) and its edge (the wait
        from the trigger's end, or from the action's end on a timeout)."""
        a, nxt, trig, t, r = step
        node = self.nodes[a.label]
        node.duration.values.append(a.end - a.start)
        if nxt is None:
            return (a.label, t, r, END)
        wait = nxt.start - a.end
        node.gap.values.append(wait)
        edge = self.edges[(a.label, nxt.label, t)]       # t: TIMEOUT when nothing triggered
        if trig is None:
            edge.values.append(wait)
            node.timeout.values.append(wait)
        else:
            edge.values.append(nxt.start - trig.end)
            node.count_trigger(a, nxt, trig, tol)
        return (a.label, t, r, nxt.label)

    def merged(self, other: "Statistics") -> "Statistics":
        """The statistics of both sets (as if counted in one pass)."""
        if (self.tolerance, self.relations) != (other.tolerance, other.relations):
            raise ModelError(f"cannot merge statistics counted with tolerance {other.tolerance} and "
                             f"relations {other.relations!r} into ones with {self.tolerance} and "
                             f"{self.relations!r}", field="statistics")
        out = Statistics(self.tolerance, self.relations, self.transitions | other.transitions,
                         self.demonstrations + other.demonstrations,
                         max(self.longest, other.longest),
                         max(self.longest_response, other.longest_response),
                         sorted(set(self.sources) | set(other.sources))[:MAX_SOURCES])
        for label in set(self.nodes) | set(other.nodes):
            out.nodes[label] = self.nodes.get(label, NodeStats()).merged(
                other.nodes.get(label, NodeStats()))
        for key in set(self.edges) | set(other.edges):
            out.edges[key] = self.edges.get(key, Total()).merged(other.edges.get(key, Total()))
        out.sequences = self.sequences + other.sequences
        out.perception = self.perception.merged(other.perception)
        if (self.turns is None) != (other.turns is None):
            raise ModelError("cannot merge statistics counted through perception (--perceived) "
                             "with ones that were not", field="statistics.turns")
        if self.turns is not None:
            out.turns = self.turns + other.turns
        if self.clean is not None or other.clean is not None:
            out.clean = self.clean.merged(other.clean) if self.clean and other.clean \
                else (self.clean or other.clean)
        out.clean_sequences = self.clean_sequences + other.clean_sequences
        return out

    # --- plain data --------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        return {
            "tolerance": self.tolerance, "relations": self.relations,
            "transitions": sorted(self.transitions), "demonstrations": self.demonstrations,
            "longest": self.longest, "longest_response": self.longest_response,
            "sources": list(self.sources),
            "nodes": {k: {"duration": n.duration.to_list(), "timeout": n.timeout.to_list(),
                          "gap": n.gap.to_list(), "start": n.start, "terminal": n.terminal,
                          "overlapped": n.overlapped, "triggered": n.triggered, "late": n.late,
                          "onset": n.onset, **n.decided_dict()}
                      for k, n in sorted(self.nodes.items())},
            "edges": [[o, d, t, *w.to_list()] for (o, d, t), w in sorted(self.edges.items())],
            "sequences": [[n, [list(step) for step in seq]]
                          for seq, n in sorted(self.sequences.items(), key=lambda x: (-x[1], x[0]))],
            "perception": self.perception.to_dict(),
            **({} if self.turns is None else {"turns": [
                [n, [[a, nxt, None if pre is None else list(pre), [list(c) for c in cands]]
                     for a, nxt, pre, cands in seq]]
                for seq, n in sorted(self.turns.items(), key=lambda x: (-x[1], x[0]))]}),
            **({} if self.clean is None else {"clean": self.clean.to_dict()}),
            **({} if not self.clean_sequences else {"clean_sequences": [
                [n, [list(step) for step in seq]] for seq, n in
                sorted(self.clean_sequences.items(), key=lambda x: (-x[1], x[0]))]}),
        }

    @classmethod
    def from_dict(cls, d: Any) -> "Statistics":
        """The statistics of a kept block, checked first (`check_statistics`); what the check
        does not cover (the perceived counts: `clean`, `clean_sequences`, `turns`) is checked
        as it is read, and anything else malformed is a `ModelError` naming the block."""
        where = "statistics"
        check_statistics(d, where)
        try:
            s = cls(float(d["tolerance"]), str(d["relations"]), set(map(str, d["transitions"])),
                    int(d["demonstrations"]), int(d["longest"]), float(d["longest_response"]),
                    [str(x) for x in d["sources"]])
            for label, nd in dict(d["nodes"]).items():
                s.nodes[str(label)] = NodeStats.from_dict(nd, f"{where}.nodes.{label}")
            for i, row in enumerate(d["edges"]):
                o, dst, t, text, n = row
                s.edges[(str(o), str(dst), str(t))] = Total.from_list([text, n], f"{where}.edges[{i}]")
            s.sequences = _read_sequences(d["sequences"], f"{where}.sequences")
            s.perception = _perception_counts(d.get("perception"), f"{where}.perception")
            if d.get("clean") is not None:
                s.clean = _perception_counts(d["clean"], f"{where}.clean")
            s.clean_sequences = _read_sequences(d.get("clean_sequences", []),
                                                f"{where}.clean_sequences", s.nodes)
            if "turns" in d:
                s.turns = read_turns(d["turns"], s, f"{where}.turns")
        except ModelError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise ModelError(f"malformed statistics ({type(exc).__name__}: {exc})", field=where) from None
        return s


def _read_sequences(items: Any, where: str, known: dict | None = None) -> Counter:
    """[[count, [[action, trigger, relation, next], ...]], ...] as `Statistics.sequences`;
    `known`: the actions must be among these (nodes)."""
    out: Counter = Counter()
    for i, (n, seq) in enumerate(items):
        steps = tuple(tuple(str(x) for x in step) for step in seq)
        if not steps or any(len(step) != 4 for step in steps) or int(n) < 1 \
                or (known is not None and any(step[0] not in known for step in steps)):
            raise ModelError("expected [count, [[action, trigger, relation, next], ...]]"
                             + (" of known actions" if known is not None else ""),
                             field=f"{where}[{i}]")
        out[steps] += int(n)
    return out


def _perception_counts(d: Any, where: str) -> PerceptionCounts:
    """`PerceptionCounts.from_dict`, its (field, message) refusal as a `ModelError`."""
    try:
        return PerceptionCounts.from_dict(d, where)
    except ValueError as exc:
        raise ModelError(exc.args[1], field=exc.args[0]) from None


def count(demos: Iterable[Demonstration], transitions: Iterable[str], tolerance: float,
          relations: str = "allen", sources: Iterable[str] = (), perceived: bool = False,
          clean: Iterable[Demonstration] = ()) -> Statistics:
    """The statistics of a set of demonstrations, one demonstration at a time; `perceived`:
    recorded through a recogniser (`Statistics.turns`), with `clean` recordings' durations
    (`Statistics.clean`)."""
    stats = Statistics(tolerance, relations, set(transitions))
    if perceived:
        stats.turns = Counter()
        stats.clean = PerceptionCounts()
        decisions = Statistics(tolerance, relations, set(transitions))
        for d in clean:
            stats.clean.add(d, set(transitions))
            decisions.add(d)
        stats.clean_sequences = decisions.sequences
        if not stats.clean.n:
            stats.clean = None
    given = set(sources)
    seen: set[str] = set()
    for d in demos:
        stats.add(d)
        if d.source:
            seen.add(d.source)
    stats.sources = heapq.nsmallest(MAX_SOURCES, given or seen)    # sorted()[:MAX_SOURCES]
    return stats


