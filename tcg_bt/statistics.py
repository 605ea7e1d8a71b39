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
import re
from array import array
from bisect import bisect_left
from collections import Counter, defaultdict
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any, Iterable

from .context import END, FEATURES, NONE, TIMEOUT
from .demonstrations import Demonstration
from .errors import InputError, ModelError
from .limits import MAX_INT_DIGITS, MAX_SECONDS, integer, number, token
from .intervals import POINT, RELATIONS, relation_of
from .perception import LOW, PerceptionCounts
from .model.schema import MAX_ACTIONS, MAX_DURATION, RELATIONS as RELATION_SETS, RESERVED_ACTIONS, \
    RESERVED_TRANSITIONS

Step = tuple[str, str, str, str]      # (action, trigger T, relation R, next action or END)
# A decision as recorded through perception: (action, next action or END, the detection
# before the action began or None, the detections begun during the turn), each detection
# (label, relation R to the action, duration bin of `PerceptionCounts`, whether the next
# action began before it ended) -- its duration as the filter merges it (same-label pieces
# closer than max_dropout)
Detected = tuple[str, str, int, bool]
Turn = tuple[str, str, "Detected | None", "tuple[Detected, ...]"]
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
    # counted `perceived` (recordings made through a recogniser): per distinct demonstration,
    # each decision with every detection that could have triggered it (`Turn`), so that
    # `fit` can tell the fragments the teacher ignored and count the TCG from what the
    # filter keeps; None: not counted so
    turns: Counter | None = None
    clean: PerceptionCounts | None = None   # durations of clean recordings (--perception-from)
    clean_sequences: Counter = field(default_factory=Counter)   # ... and their decisions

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
        if self.turns is not None:
            self.turns[_turns(robot, obs, tol, point, self.perception.max_dropout)] += 1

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
                          "onset": n.onset}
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
        """The statistics of a kept block, checked first (`check_statistics`)."""
        where = "statistics"
        check_statistics(d, where)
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
                if d.get("clean") is not None:
                    s.clean = PerceptionCounts.from_dict(d["clean"], f"{where}.clean")
                for i, (n, seq) in enumerate(d.get("clean_sequences", [])):
                    steps = tuple(tuple(str(x) for x in step) for step in seq)
                    if not steps or any(len(step) != 4 for step in steps) or int(n) < 1 \
                            or any(step[0] not in s.nodes for step in steps):
                        raise ModelError("expected [count, [[action, trigger, relation, next], "
                                         "...]] of known actions",
                                         field=f"{where}.clean_sequences[{i}]")
                    s.clean_sequences[steps] += int(n)
            except ValueError as exc:
                raise ModelError(exc.args[1], field=exc.args[0]) from None
            if "turns" in d:
                s.turns = _read_turns(d["turns"], s, f"{where}.turns")
        except ModelError:
            raise
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError) as exc:
            raise ModelError(f"malformed statistics ({type(exc).__name__}: {exc})", field=where) from None
        return s


def _turns(robot: list, obs: list, tol: float, point: bool, dropout: float) -> tuple:
    """The decisions of one demonstration as `Turn`s (`Statistics.add`), each detection a
    response as the run-time filter merges it: same-label pieces closer than `dropout`,
    never across the start of a robot action. Without any piece closer than that and
    without any detection dropped, `derive` makes of them exactly the recorded steps."""
    rstarts = [a.start for a in robot]
    spans: list[list] = []           # [start, end, label] of each merged response, by start
    last: dict[str, list] = {}
    for o in obs:
        g = last.get(o.label)
        if g is not None and o.start - g[1] < dropout \
                and bisect_left(rstarts, o.start + tol) == bisect_left(rstarts, g[1] + tol):
            g[1] = max(g[1], o.end)
        else:
            g = last[o.label] = [o.start, o.end, o.label]
            spans.append(g)
    bin_of = PerceptionCounts()._bin
    starts = [g[0] for g in spans]
    out = []
    last_i = len(robot) - 1
    for i, a in enumerate(robot):
        nxt = robot[i + 1] if i < last_i else None
        j = bisect_left(starts, nxt.start - tol if nxt is not None else a.end + tol) - 1
        k = bisect_left(starts, a.start - tol)

        def det(m: int) -> tuple[str, str, int, bool]:
            g = spans[m]
            r = relation_of(g[0], g[1], a.start, a.end, tol)
            # and whether the next action began while it was still going on
            return (g[2], POINT[r] if point else r, bin_of(g[1] - g[0]),
                    nxt is not None and nxt.start < g[1] - tol)
        p = min(j, k - 1)
        out.append((a.label, END if nxt is None else nxt.label, det(p) if p >= 0 else None,
                    tuple(det(m) for m in range(k, j + 1))))
    return tuple(out)


def derive(turns: tuple, keep) -> tuple:
    """The steps (`Step`) of one demonstration's `Turn`s with only the detections
    `keep(detection)` accepts: the trigger is the last detection kept of the turn; none
    kept, a timeout (with the relation of the detection before the action, when kept)."""
    out = []
    for a, nxt, pre, cands in turns:
        t = None
        for c in reversed(cands):
            if keep(c):
                t = c
                break
        if t is not None:
            out.append((a, t[0], t[1], nxt))
        else:
            out.append((a, TIMEOUT, pre[1] if pre is not None and keep(pre) else NONE, nxt))
    return tuple(out)


def _read_turns(v: Any, stats: "Statistics", where: str) -> Counter:
    """A kept `turns` block, checked: counts >= 1, known actions, triggers and relations,
    integer bins, one turn per recorded step (the steps `derive` makes when nothing is
    dropped must be the sequences counted)."""
    names = set(RELATIONS if stats.relations == "allen" else POINT.values())
    out: Counter = Counter()
    try:
        for i, (n, seq) in enumerate(v):
            w = f"{where}[{i}]"
            if isinstance(n, bool) or not isinstance(n, int) or n < 1 or not seq:
                raise ModelError("expected [count >= 1, [turn, ...]]", field=w)
            turns = []
            for a, nxt, pre, cands in seq:
                if a not in stats.nodes or (nxt != END and nxt not in stats.nodes):
                    raise ModelError(f"unknown action {token(a)} or {token(nxt)}", field=w)
                dets = [tuple(x) for x in ([] if pre is None else [pre]) + list(cands)]
                for lab, r, b, over in dets:
                    if lab not in stats.transitions or r not in names \
                            or isinstance(b, bool) or not isinstance(b, int) \
                            or not isinstance(over, bool):
                        raise ModelError(f"malformed detection [{token(lab)}, {token(r)}, "
                                         f"{token(b)}, {token(over)}]", field=w)
                turns.append((str(a), str(nxt), None if pre is None else tuple(pre),
                              tuple(tuple(c) for c in cands)))
            out[tuple(turns)] += n
    except ModelError:
        raise
    except (TypeError, ValueError):
        raise ModelError("expected [[count, [[action, next, detection|null, [detection, ...]], "
                         "...]], ...]", field=where) from None
    lengths, recorded = Counter(), Counter()
    for seq, n in out.items():
        lengths[len(seq)] += n
    for seq, n in stats.sequences.items():
        recorded[len(seq)] += n
    if lengths != recorded:
        raise ModelError(f"counts disagree: the turns count {sum(out.values())} demonstrations "
                         f"of other lengths than the sequences' {stats.demonstrations}", field=where)
    return out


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


# --- a kept block, checked as strictly as a model (`tcg-bt learn --update` reads it) ---------
_FRACTION = re.compile(r"(-?[0-9]{1,4000})/([0-9]{1,4000})\Z")
_STAT_KEYS = ("tolerance", "relations", "transitions", "demonstrations", "longest",
              "longest_response", "sources", "nodes", "edges", "sequences")
_NODE_COUNTS = ("start", "terminal", "overlapped", "triggered", "late")
_BIG = 10**MAX_INT_DIGITS - 1
_SPAN = int(MAX_DURATION)        # a value counted in a sum: a difference of two times


def check_statistics(d: Any, where: str = "statistics") -> None:
    """Raise `ModelError(field=...)` on the first field of a kept statistics block that is
    wrong, so that whatever passes can be merged and fitted into a model that loads.

    Types and ranges (finite numbers, sums "NUM/DEN" of at most `_SPAN` per value,
    non-negative durations and counts, at most `MAX_ACTIONS` decisions in a sequence);
    every name known (nodes are not END, START or a transition; edges, sequences and
    perception counts name known nodes, triggers and relations; histogram bins lie
    between the shortest and the longest duration); and counts that agree with each
    other as counting makes them (a node's occurrences = its steps in the sequences = its
    gaps + its endings; its gaps = its edges' counts = its timeouts + its triggered
    steps; the edges = the sequences' steps; starts = endings = sequences = demonstrations;
    `longest` = the longest sequence)."""
    if not isinstance(d, dict):
        raise ModelError(f"expected a mapping, got {type(d).__name__}", field=where)
    for key in _STAT_KEYS:
        if key not in d:
            raise ModelError("missing field", field=f"{where}.{key}")
    number(d["tolerance"], f"{where}.tolerance", 0.0, MAX_SECONDS, error=ModelError)
    relations = d["relations"]
    if relations not in RELATION_SETS:
        raise ModelError(f"unknown relations {token(relations)}, expected one of "
                         f"{', '.join(RELATION_SETS)}", field=f"{where}.relations")
    names = set(RELATIONS if relations == "allen" else POINT.values()) | {NONE}
    transitions = _label_list(d["transitions"], f"{where}.transitions")
    for t in transitions:
        if t in RESERVED_TRANSITIONS:
            raise ModelError(f"{t!r} is reserved (the trigger of a timeout) and cannot be a "
                             "transition", field=f"{where}.transitions")
    triggers = set(transitions) | {TIMEOUT}
    demos = integer(d["demonstrations"], f"{where}.demonstrations", 1, _BIG, error=ModelError)
    longest = integer(d["longest"], f"{where}.longest", 1, MAX_ACTIONS, error=ModelError)
    number(d["longest_response"], f"{where}.longest_response", 0.0, MAX_DURATION, error=ModelError)
    sources = d["sources"]
    if not isinstance(sources, list) or len(sources) > MAX_SOURCES \
            or not all(isinstance(x, str) for x in sources):
        raise ModelError(f"expected a list of at most {MAX_SOURCES} names", field=f"{where}.sources")

    nodes = d["nodes"]
    if not isinstance(nodes, dict) or not nodes:
        raise ModelError("expected a mapping of the nodes' counts, with one node at least",
                         field=f"{where}.nodes")
    occurrences, gaps, timeouts = {}, {}, {}
    for label, nd in nodes.items():
        w = f"{where}.nodes.{label}"
        if not isinstance(label, str) or not label:
            raise ModelError(f"a node label must be text, got {type(label).__name__}",
                             field=f"{where}.nodes")
        if label in RESERVED_ACTIONS:
            raise ModelError(f"{label!r} is reserved (the model's own marker) and cannot be an "
                             "action", field=w)
        if label in triggers:
            raise ModelError(f"{label!r} is both an action and a transition", field=w)
        if not isinstance(nd, dict):
            raise ModelError(f"expected a mapping, got {type(nd).__name__}", field=w)
        for key in ("duration", "timeout", "gap", *_NODE_COUNTS, "onset"):
            if key not in nd:
                raise ModelError("missing field", field=f"{w}.{key}")
        n = _total(nd["duration"], f"{w}.duration", 0, 1, least=1)
        gap = _total(nd["gap"], f"{w}.gap", -1, 1)
        timeout = _total(nd["timeout"], f"{w}.timeout", -1, 1)
        c = {k: integer(nd[k], f"{w}.{k}", 0, n, error=ModelError) for k in _NODE_COUNTS}
        if gap + c["terminal"] != n:
            raise ModelError(f"counts disagree: {gap} gaps + {c['terminal']} endings, expected "
                             f"{n} (the node's occurrences)", field=f"{w}.gap")
        if timeout + c["triggered"] != gap:
            raise ModelError(f"counts disagree: {timeout} timeouts + {c['triggered']} triggered, "
                             f"expected {gap} (the node's gaps)", field=f"{w}.triggered")
        for key in ("overlapped", "late"):
            if c[key] > c["triggered"]:
                raise ModelError(f"must be at most {c['triggered']} (triggered), got {c[key]}",
                                 field=f"{w}.{key}")
        onset = nd["onset"]
        if (onset is None) != (c["triggered"] == 0):
            raise ModelError("must be null exactly when the node was never triggered",
                             field=f"{w}.onset")
        if onset is not None:
            number(onset, f"{w}.onset", -MAX_DURATION, MAX_DURATION, error=ModelError)
        occurrences[label], gaps[label], timeouts[label] = n, gap, timeout
    for key, what in (("start", "starts"), ("terminal", "endings")):
        total = sum(nd[key] for nd in nodes.values())
        if total != demos:
            raise ModelError(f"counts disagree: the nodes' {what} add up to {total}, expected "
                             f"{demos} (demonstrations)", field=f"{where}.nodes")

    edges = d["edges"]
    if not isinstance(edges, list):
        raise ModelError(f"expected a list, got {type(edges).__name__}", field=f"{where}.edges")
    edge_counts: dict[tuple[str, str, str], int] = {}
    for i, row in enumerate(edges):
        w = f"{where}.edges[{i}]"
        if not isinstance(row, list) or len(row) != 5:
            raise ModelError('expected [origin, destination, trigger, "NUM/DEN", count]', field=w)
        o, dst, t = row[:3]
        for x, what in ((o, "origin"), (dst, "destination")):
            if not isinstance(x, str) or x not in nodes:
                raise ModelError(f"unknown node {token(x)} as {what}", field=w)
        if not isinstance(t, str) or t not in triggers:
            raise ModelError(f"trigger {token(t)} is neither a transition nor {TIMEOUT}", field=w)
        if (o, dst, t) in edge_counts:
            raise ModelError(f"edge {o} -> {dst} on {t} is listed twice", field=w)
        edge_counts[(o, dst, t)] = _total(row[3:], w, -1, 1, least=1)
    per = {label: [0, 0] for label in nodes}         # edges out of a node: all, timeouts
    for (o, _, t), n in edge_counts.items():
        per[o][0] += n
        if t == TIMEOUT:
            per[o][1] += n
    for label, (n_out, n_timeout) in per.items():
        if n_out != gaps[label]:
            raise ModelError(f"counts disagree: the edges from {label} count {n_out}, the "
                             f"node's gaps {gaps[label]}", field=f"{where}.nodes.{label}.gap")
        if n_timeout != timeouts[label]:
            raise ModelError(f"counts disagree: the timeout edges from {label} count {n_timeout}, "
                             f"the node's timeouts {timeouts[label]}",
                             field=f"{where}.nodes.{label}.timeout")

    sequences = d["sequences"]
    if not isinstance(sequences, list):
        raise ModelError(f"expected a list, got {type(sequences).__name__}",
                         field=f"{where}.sequences")
    seen_steps: dict[tuple[str, str, str], int] = {}
    steps_of = dict.fromkeys(nodes, 0)
    starts, ends = dict.fromkeys(nodes, 0), dict.fromkeys(nodes, 0)
    total, most = 0, 0
    for i, item in enumerate(sequences):
        w = f"{where}.sequences[{i}]"
        if not isinstance(item, list) or len(item) != 2 or not isinstance(item[1], list) \
                or not item[1]:
            raise ModelError("expected [count, [[action, trigger, relation, next], ...]]", field=w)
        times = integer(item[0], f"{w}[0]", 1, _BIG, error=ModelError)
        seq = item[1]
        if len(seq) > longest:
            raise ModelError(f"{len(seq)} decisions, more than longest ({longest})", field=w)
        last = len(seq) - 1
        for j, step in enumerate(seq):
            sw = f"{w}[1][{j}]"
            if not isinstance(step, list) or len(step) != 4 or \
                    not all(isinstance(x, str) for x in step):
                raise ModelError("expected [action, trigger, relation, next]", field=sw)
            a, t, r, nxt = step
            if a not in nodes:
                raise ModelError(f"unknown node {token(a)}", field=sw)
            if t not in triggers:
                raise ModelError(f"trigger {token(t)} is neither a transition nor {TIMEOUT}",
                                 field=sw)
            if r not in names:
                raise ModelError(f"unknown relation {token(r)} for relations {relations!r}",
                                 field=sw)
            if t != TIMEOUT and r == NONE:
                raise ModelError(f"a step triggered by {t} needs a relation, got {NONE!r}", field=sw)
            want = seq[j + 1][0] if j < last and isinstance(seq[j + 1], list) and seq[j + 1] \
                else END
            if nxt != want:
                raise ModelError(f"next action {token(nxt)}, expected {token(want)} "
                                 f"({'the end' if j == last else 'the following step'})", field=sw)
            steps_of[a] += times
            if j < last:
                key = (a, nxt, t)
                seen_steps[key] = seen_steps.get(key, 0) + times
        starts[seq[0][0]] += times
        ends[seq[-1][0]] += times
        total += times
        most = max(most, len(seq))
    if total != demos:
        raise ModelError(f"counts disagree: the sequences count {total} demonstrations, expected "
                         f"{demos}", field=f"{where}.sequences")
    if most != longest:
        raise ModelError(f"counts disagree: the longest sequence has {most} decisions, "
                         f"expected {longest}", field=f"{where}.longest")
    for label, nd in nodes.items():
        for got, want, what in ((steps_of[label], occurrences[label], "occurrences"),
                                (starts[label], nd["start"], "starts"),
                                (ends[label], nd["terminal"], "endings")):
            if got != want:
                raise ModelError(f"counts disagree: the sequences have {got} {what} of {label}, "
                                 f"the node {want}", field=f"{where}.nodes.{label}")
    if seen_steps != edge_counts:
        key = min(set(seen_steps) ^ set(edge_counts) or
                  {k for k in seen_steps if seen_steps[k] != edge_counts[k]})
        raise ModelError(f"counts disagree: the sequences step {key[0]} -> {key[1]} on {key[2]} "
                         f"{seen_steps.get(key, 0)} times, the edges {edge_counts.get(key, 0)}",
                         field=f"{where}.edges")
    _check_perception_counts(d.get("perception"), set(transitions), f"{where}.perception")
    _check_options(d.get("options"), nodes, f"{where}.options")


def _total(v: Any, fld: str, lo: int, hi: int, least: int = 0) -> int:
    """A kept sum ["NUM/DEN", n] of n >= `least` values, each in [lo, hi] x `_SPAN`; returns n."""
    if not isinstance(v, list) or len(v) != 2:
        raise ModelError('expected ["NUM/DEN", count]', field=fld)
    text, n = v
    m = _FRACTION.match(text) if isinstance(text, str) else None
    if m is None:
        raise ModelError(f'expected a sum "NUM/DEN", got {token(text)}', field=fld)
    n = integer(n, fld, least, _BIG, error=ModelError)
    num, den = int(m[1]), int(m[2])
    if den == 0:
        raise ModelError("a sum with denominator 0", field=fld)
    if not lo * _SPAN * n * den <= num <= hi * _SPAN * n * den:
        what = "no values" if n == 0 else f"{n} values" + (" of at least 0" if lo == 0 else "")
        raise ModelError(f"a sum out of range for {what} (each within +-{MAX_DURATION:g} s)",
                         field=fld)
    return n


def _label_list(v: Any, fld: str) -> list[str]:
    if not isinstance(v, list) or not all(isinstance(x, str) and x for x in v):
        raise ModelError("expected a list of labels", field=fld)
    if len(set(v)) != len(v):
        raise ModelError("a label is listed twice", field=fld)
    return v


def _check_perception_counts(p: Any, transitions: set[str], where: str) -> None:
    """What `PerceptionCounts.from_dict` reads, checked: numbers finite and in range, one
    to `LOW` lowest durations, the bins of the histogram between those of the shortest
    and the longest duration, adding up to the count."""
    if p is None:
        return
    if not isinstance(p, dict):
        raise ModelError(f"expected a mapping, got {type(p).__name__}", field=where)
    for key in ("max_dropout", "complete", "labels"):
        if key not in p:
            raise ModelError("missing field", field=f"{where}.{key}")
    number(p["max_dropout"], f"{where}.max_dropout", 0.0, MAX_DURATION, error=ModelError)
    if not isinstance(p["complete"], bool):
        raise ModelError(f"expected bool, got {type(p['complete']).__name__}",
                         field=f"{where}.complete")
    if p.get("any_gap") is not None:
        number(p["any_gap"], f"{where}.any_gap", 0.0, MAX_DURATION, error=ModelError)
    labels = p["labels"]
    if not isinstance(labels, dict):
        raise ModelError(f"expected a mapping, got {type(labels).__name__}", field=f"{where}.labels")
    counts = PerceptionCounts()
    for label, ld in labels.items():
        w = f"{where}.labels.{label}"
        if label not in transitions:
            raise ModelError(f"{token(label)} is not a transition", field=w)
        if not isinstance(ld, dict):
            raise ModelError(f"expected a mapping, got {type(ld).__name__}", field=w)
        for key in ("n", "lowest", "highest", "hist"):
            if key not in ld:
                raise ModelError("missing field", field=f"{w}.{key}")
        n = integer(ld["n"], f"{w}.n", 1, _BIG, error=ModelError)
        low = ld["lowest"]
        if not isinstance(low, list) or len(low) != min(n, LOW):
            raise ModelError(f"expected a list of the {min(n, LOW)} shortest durations",
                             field=f"{w}.lowest")
        for k, x in enumerate(low):
            number(x, f"{w}.lowest[{k}]", 0.0, MAX_DURATION, error=ModelError)
        if low != sorted(low):
            raise ModelError("the shortest durations must be in increasing order", field=f"{w}.lowest")
        high = number(ld["highest"], f"{w}.highest", float(low[-1]), MAX_DURATION, error=ModelError)
        if ld.get("gap") is not None:
            number(ld["gap"], f"{w}.gap", 0.0, MAX_DURATION, error=ModelError)
        hist = ld["hist"]
        if not isinstance(hist, list):
            raise ModelError("expected a list of [bin, count]", field=f"{w}.hist")
        lo_bin, hi_bin = counts._bin(float(low[0])), counts._bin(high)
        bins, total = set(), 0
        for k, item in enumerate(hist):
            hw = f"{w}.hist[{k}]"
            if not isinstance(item, list) or len(item) != 2:
                raise ModelError("expected [bin, count]", field=hw)
            b = integer(item[0], hw, lo_bin, hi_bin, error=ModelError) if not isinstance(
                item[0], bool) and isinstance(item[0], int) else None
            if b is None:
                raise ModelError(f"expected an integer bin, got {type(item[0]).__name__}", field=hw)
            if b in bins:
                raise ModelError(f"bin {b} is listed twice", field=hw)
            bins.add(b)
            total += integer(item[1], hw, 1, _BIG, error=ModelError)
        if total != n:
            raise ModelError(f"counts disagree: the histogram counts {total}, expected {n}",
                             field=f"{w}.hist")


def _check_options(o: Any, nodes: dict, where: str) -> None:
    """How the model was fitted (`learning.update` fits the merged statistics alike)."""
    if o is None:
        return
    if not isinstance(o, dict):
        raise ModelError(f"expected a mapping, got {type(o).__name__}", field=where)
    feats = o.get("features", list(FEATURES))
    if not isinstance(feats, list) or not all(isinstance(f, str) and f in FEATURES for f in feats) \
            or len(set(feats)) != len(feats):
        raise ModelError(f"expected a list of context features ({', '.join(FEATURES)})",
                         field=f"{where}.features")
    fallback = o.get("fallback", "auto")
    if fallback is not None and (not isinstance(fallback, str) or
                                 (fallback != "auto" and fallback not in nodes)):
        raise ModelError(f"fallback {token(fallback)} is not a node, auto or null",
                         field=f"{where}.fallback")
