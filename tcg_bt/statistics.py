"""What learning counts: the sufficient statistics of a TCG, which merge.

Learning is two steps: `count` reads demonstrations into `Statistics` (sums, counts
and each distinct sequence of decisions with how often it occurred), and
`tcg_bt.learning.fit` turns statistics into a model. Statistics of two sets merge
by adding them, so a model that keeps its statistics (`tcg-bt learn --update`) can
take new demonstrations without the old files, and shards counted apart (`--jobs`,
or machines of a cluster) merge into exactly the model of one pass over everything:
sums are kept exact (fractions), everything else is counts, maxima and sets.
"""
from __future__ import annotations

import heapq
import math
from array import array
from bisect import bisect_left
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterable

from .context import NONE, TIMEOUT
from .demonstrations import Demonstration
from .errors import InputError, ModelError
from .intervals import POINT, relation_of
from .perception import PerceptionCounts

Step = tuple[str, str, str, str]      # (action, trigger T, relation R, next action or END)
MAX_SOURCES = 20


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

    def merged(self, o: "NodeStats") -> "NodeStats":
        onsets = [x for x in (self.onset, o.onset) if x is not None]
        return NodeStats(self.duration.merged(o.duration), self.timeout.merged(o.timeout),
                         self.gap.merged(o.gap), self.start + o.start, self.terminal + o.terminal,
                         self.overlapped + o.overlapped, self.triggered + o.triggered,
                         self.late + o.late, max(onsets) if onsets else None)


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
    sequences: Counter = field(default_factory=Counter)   # tuple[Step, ...] -> demonstrations
    perception: PerceptionCounts = field(default_factory=PerceptionCounts)   # tcg_bt.perception

    def add(self, demo: Demonstration) -> None:
        """Count one demonstration (linear in its length).

        The decisions are `tcg_bt.context.recorded_steps`, written out here (this runs once
        per demonstration of a corpus): the same steps, triggers and relations."""
        tol = self.tolerance
        robot = [a for a in demo.actions if not a.transition]
        obs = [a for a in demo.actions if a.transition]
        if not robot:
            raise InputError("demonstration has no non-transition (robot) action",
                             demo.source or demo.name)
        nodes, edges = self.nodes, self.edges
        self.perception.add(demo)
        self.demonstrations += 1
        nodes[robot[0].label].start += 1
        nodes[robot[-1].label].terminal += 1
        if obs:
            longest = max([o.end - o.start for o in obs])
            if longest > self.longest_response:
                self.longest_response = longest
        point = self.relations == "point"
        starts = [o.start for o in obs]
        seq = []
        last_i = len(robot) - 1
        for i, a in enumerate(robot):
            label, a_start, a_end = a.label, a.start, a.end
            node = nodes[label]
            node.duration.values.append(a_end - a_start)
            # the responses begun before the next action (the ending: before a ended, + tol)
            nxt = robot[i + 1] if i < last_i else None
            j = bisect_left(starts, nxt.start - tol if nxt is not None else a_end + tol) - 1
            if j < 0:
                trig, t, r = None, TIMEOUT, NONE
            else:
                last = obs[j]
                r = relation_of(last.start, last.end, a_start, a_end, tol)
                if point:
                    r = POINT[r]
                if last.start >= a_start - tol:
                    trig, t = last, last.label
                else:
                    trig, t = None, TIMEOUT
            if nxt is None:
                seq.append((label, t, r, "END"))
                continue
            seq.append((label, t, r, nxt.label))
            wait = nxt.start - a_end
            node.gap.values.append(wait)
            if trig is None:
                edges[(label, nxt.label, TIMEOUT)].values.append(wait)
                node.timeout.values.append(wait)
            else:
                edges[(label, nxt.label, t)].values.append(nxt.start - trig.end)
                node.triggered += 1
                onset = trig.start - a_end
                if node.onset is None or onset > node.onset:
                    node.onset = onset
                if onset > 0:
                    node.late += 1
                if nxt.start < trig.end - tol:
                    node.overlapped += 1
        self.sequences[tuple(seq)] += 1
        if len(seq) > self.longest:
            self.longest = len(seq)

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
                          "onset": n.onset}
                      for k, n in sorted(self.nodes.items())},
            "edges": [[o, d, t, *w.to_list()] for (o, d, t), w in sorted(self.edges.items())],
            "sequences": [[n, [list(step) for step in seq]]
                          for seq, n in sorted(self.sequences.items(), key=lambda x: (-x[1], x[0]))],
            "perception": self.perception.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: Any) -> "Statistics":
        where = "statistics"
        if not isinstance(d, dict):
            raise ModelError("expected a mapping", field=where)
        try:
            s = cls(float(d["tolerance"]), str(d["relations"]), set(map(str, d["transitions"])),
                    int(d["demonstrations"]), int(d["longest"]), float(d["longest_response"]),
                    [str(x) for x in d["sources"]])
            for label, nd in dict(d["nodes"]).items():
                w = f"{where}.nodes.{label}"
                onset = nd.get("onset")
                s.nodes[str(label)] = NodeStats(
                    Total.from_list(nd["duration"], f"{w}.duration"),
                    Total.from_list(nd["timeout"], f"{w}.timeout"),
                    Total.from_list(nd["gap"], f"{w}.gap"), int(nd["start"]), int(nd["terminal"]),
                    int(nd["overlapped"]), int(nd["triggered"]), int(nd["late"]),
                    None if onset is None else float(onset))
            for i, row in enumerate(d["edges"]):
                o, dst, t, text, n = row
                s.edges[(str(o), str(dst), str(t))] = Total.from_list([text, n], f"{where}.edges[{i}]")
            for i, (n, seq) in enumerate(d["sequences"]):
                steps = tuple(tuple(str(x) for x in step) for step in seq)
                if not steps or any(len(step) != 4 for step in steps) or int(n) < 1:
                    raise ModelError("expected [count, [[action, trigger, relation, next], ...]]",
                                     field=f"{where}.sequences[{i}]")
                s.sequences[steps] += int(n)
            try:
                s.perception = PerceptionCounts.from_dict(d.get("perception"))
            except ValueError as exc:
                raise ModelError(exc.args[1], field=exc.args[0]) from None
        except ModelError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise ModelError(f"malformed statistics ({type(exc).__name__}: {exc})", field=where) from None
        return s


def count(demos: Iterable[Demonstration], transitions: Iterable[str], tolerance: float,
          relations: str = "allen", sources: Iterable[str] = ()) -> Statistics:
    """The statistics of a set of demonstrations, one demonstration at a time."""
    stats = Statistics(tolerance, relations, set(transitions))
    given = set(sources)
    seen: set[str] = set()
    for d in demos:
        stats.add(d)
        if d.source:
            seen.add(d.source)
    stats.sources = heapq.nsmallest(MAX_SOURCES, given or seen)    # sorted()[:MAX_SOURCES]
    return stats
