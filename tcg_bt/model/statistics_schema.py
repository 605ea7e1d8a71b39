"""The schema of a model's kept `statistics` block: what `tcg-bt learn --update` merges.

Why: a model learned with `--keep-statistics` carries the sufficient statistics it was
counted from (`tcg_bt.learning.statistics`), and `--update` merges new demonstrations into
them and fits the result. A block that is wrong would load, merge and then fail (or fit a
wrong model) far from the file, so `check_statistics` refuses it at load time as strictly
as `schema` refuses a model: a `ModelError` naming the first field that is wrong.
"""
from __future__ import annotations

import re
from typing import Any, NamedTuple

from ..context import END, FEATURES, NONE, TIMEOUT
from ..errors import ModelError
from ..limits import MAX_INT_DIGITS, MAX_SECONDS, integer, number, token
from ..intervals import POINT, RELATIONS
from ..perception import LOW, PerceptionCounts
from .schema import MAX_ACTIONS, MAX_DURATION, RELATIONS as RELATION_SETS, RESERVED_ACTIONS, \
    RESERVED_TRANSITIONS

__all__ = ["MAX_SOURCES", "check_statistics"]

MAX_SOURCES = 20                 # the source names a block lists (the first, sorted)
_FRACTION = re.compile(r"(-?[0-9]{1,4000})/([0-9]{1,4000})\Z")
_STAT_KEYS = ("tolerance", "relations", "transitions", "demonstrations", "longest",
              "longest_response", "sources", "nodes", "edges", "sequences")
_NODE_COUNTS = ("start", "terminal", "overlapped", "triggered", "late")
_BIG = 10**MAX_INT_DIGITS - 1
_SPAN = int(MAX_DURATION)        # a value counted in a sum: a difference of two times


class _Head(NamedTuple):
    """The block's top-level fields, checked: what the checks of its parts refer to."""

    relations: str
    names: set[str]              # the relations a step may have (and NONE)
    transitions: list[str]
    triggers: set[str]           # the transitions and TIMEOUT
    demos: int
    longest: int


class _NodeTotals(NamedTuple):
    """Per node: its occurrences, its gaps (waits before a next action), its timeouts."""

    occurrences: dict[str, int]
    gaps: dict[str, int]
    timeouts: dict[str, int]


class _Tally:
    """What the sequences count, to be compared with what the nodes and edges say."""

    def __init__(self, nodes: dict) -> None:
        self.steps_of = dict.fromkeys(nodes, 0)       # a node's steps in the sequences
        self.starts = dict.fromkeys(nodes, 0)
        self.ends = dict.fromkeys(nodes, 0)
        self.edges: dict[tuple[str, str, str], int] = {}   # (origin, destination, trigger) steps
        self.total = 0                                # demonstrations
        self.most = 0                                 # decisions in the longest sequence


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
    head = _check_head(d, where)
    nodes = d["nodes"]
    totals = _check_nodes(nodes, head, where)
    edges = _check_edges(d["edges"], nodes, head, where)
    _check_edges_agree_with_nodes(edges, nodes, totals, where)
    tally = _check_sequences(d["sequences"], nodes, head, where)
    _check_sequences_agree(tally, nodes, totals, edges, head, where)
    _check_perception_counts(d.get("perception"), set(head.transitions), f"{where}.perception")
    _check_options(d.get("options"), nodes, f"{where}.options")


def _check_head(d: Any, where: str) -> _Head:
    """The fields every block has, and those that are not nodes, edges or sequences."""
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
    demos = integer(d["demonstrations"], f"{where}.demonstrations", 1, _BIG, error=ModelError)
    longest = integer(d["longest"], f"{where}.longest", 1, MAX_ACTIONS, error=ModelError)
    number(d["longest_response"], f"{where}.longest_response", 0.0, MAX_DURATION, error=ModelError)
    sources = d["sources"]
    if not isinstance(sources, list) or len(sources) > MAX_SOURCES \
            or not all(isinstance(x, str) for x in sources):
        raise ModelError(f"expected a list of at most {MAX_SOURCES} names", field=f"{where}.sources")
    return _Head(relations, names, transitions, set(transitions) | {TIMEOUT}, demos, longest)


def _check_nodes(nodes: Any, head: _Head, where: str) -> _NodeTotals:
    """Each node's counts, and the nodes' starts and endings against the demonstrations."""
    if not isinstance(nodes, dict) or not nodes:
        raise ModelError("expected a mapping of the nodes' counts, with one node at least",
                         field=f"{where}.nodes")
    totals = _NodeTotals({}, {}, {})
    for label, nd in nodes.items():
        n, gap, timeout = _check_node(label, nd, head, where)
        totals.occurrences[label], totals.gaps[label], totals.timeouts[label] = n, gap, timeout
    for key, what in (("start", "starts"), ("terminal", "endings")):
        total = sum(nd[key] for nd in nodes.values())
        if total != head.demos:
            raise ModelError(f"counts disagree: the nodes' {what} add up to {total}, expected "
                             f"{head.demos} (demonstrations)", field=f"{where}.nodes")
    return totals


def _check_node(label: Any, nd: Any, head: _Head, where: str) -> tuple[int, int, int]:
    """One node's name, sums and counts, which must agree; (occurrences, gaps, timeouts)."""
    w = f"{where}.nodes.{label}"
    if not isinstance(label, str) or not label:
        raise ModelError(f"a node label must be text, got {type(label).__name__}",
                         field=f"{where}.nodes")
    if label in RESERVED_ACTIONS:
        raise ModelError(f"{label!r} is reserved (the model's own marker) and cannot be an "
                         "action", field=w)
    if label in head.triggers:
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
    if "decided" in nd:           # optional: a block kept before it has none (unknown)
        _check_decided(nd["decided"], c["triggered"], head, f"{w}.decided")
    return n, gap, timeout


def _check_decided(decided: Any, triggered: int, head: _Head, w: str) -> None:
    """Per trigger, the waits from its onset (or the action's end) to the next action: one
    sum per transition label, their counts adding up to the node's triggered steps."""
    if not isinstance(decided, dict):
        raise ModelError(f"expected a mapping of transitions to sums, got "
                         f"{type(decided).__name__}", field=w)
    total = 0
    for t, v in decided.items():
        if not isinstance(t, str) or t not in head.transitions:
            raise ModelError(f"{token(t)} is not a transition", field=w)
        total += _total(v, f"{w}.{t}", -1, 1, least=1)
    if total != triggered:
        raise ModelError(f"counts disagree: {total} waits, expected {triggered} (triggered)",
                         field=w)


def _check_edges(edges: Any, nodes: dict, head: _Head, where: str) -> dict[tuple[str, str, str], int]:
    """Each edge's nodes, trigger and sum, each edge once; the count of each edge."""
    if not isinstance(edges, list):
        raise ModelError(f"expected a list, got {type(edges).__name__}", field=f"{where}.edges")
    counts: dict[tuple[str, str, str], int] = {}
    for i, row in enumerate(edges):
        w = f"{where}.edges[{i}]"
        if not isinstance(row, list) or len(row) != 5:
            raise ModelError('expected [origin, destination, trigger, "NUM/DEN", count]', field=w)
        o, dst, t = row[:3]
        for x, what in ((o, "origin"), (dst, "destination")):
            if not isinstance(x, str) or x not in nodes:
                raise ModelError(f"unknown node {token(x)} as {what}", field=w)
        if not isinstance(t, str) or t not in head.triggers:
            raise ModelError(f"trigger {token(t)} is neither a transition nor {TIMEOUT}", field=w)
        if (o, dst, t) in counts:
            raise ModelError(f"edge {o} -> {dst} on {t} is listed twice", field=w)
        counts[(o, dst, t)] = _total(row[3:], w, -1, 1, least=1)
    return counts


def _check_edges_agree_with_nodes(edges: dict[tuple[str, str, str], int], nodes: dict,
                                  totals: _NodeTotals, where: str) -> None:
    """The edges out of a node count its gaps, the timeout edges its timeouts."""
    per = {label: [0, 0] for label in nodes}         # edges out of a node: all, timeouts
    for (o, _, t), n in edges.items():
        per[o][0] += n
        if t == TIMEOUT:
            per[o][1] += n
    for label, (n_out, n_timeout) in per.items():
        if n_out != totals.gaps[label]:
            raise ModelError(f"counts disagree: the edges from {label} count {n_out}, the "
                             f"node's gaps {totals.gaps[label]}", field=f"{where}.nodes.{label}.gap")
        if n_timeout != totals.timeouts[label]:
            raise ModelError(f"counts disagree: the timeout edges from {label} count {n_timeout}, "
                             f"the node's timeouts {totals.timeouts[label]}",
                             field=f"{where}.nodes.{label}.timeout")


def _check_sequences(sequences: Any, nodes: dict, head: _Head, where: str) -> _Tally:
    """Each sequence of decisions, counted into a `_Tally`."""
    if not isinstance(sequences, list):
        raise ModelError(f"expected a list, got {type(sequences).__name__}",
                         field=f"{where}.sequences")
    tally = _Tally(nodes)
    for i, item in enumerate(sequences):
        _check_sequence(item, nodes, head, tally, f"{where}.sequences[{i}]")
    return tally


def _check_sequence(item: Any, nodes: dict, head: _Head, tally: _Tally, w: str) -> None:
    """[count, [step, ...]]: each step known and followed by the next (the last by END)."""
    if not isinstance(item, list) or len(item) != 2 or not isinstance(item[1], list) \
            or not item[1]:
        raise ModelError("expected [count, [[action, trigger, relation, next], ...]]", field=w)
    times = integer(item[0], f"{w}[0]", 1, _BIG, error=ModelError)
    seq = item[1]
    if len(seq) > head.longest:
        raise ModelError(f"{len(seq)} decisions, more than longest ({head.longest})", field=w)
    last = len(seq) - 1
    for j, step in enumerate(seq):
        a, t, nxt = _check_step(seq, j, nodes, head, f"{w}[1][{j}]")
        tally.steps_of[a] += times
        if j < last:
            key = (a, nxt, t)
            tally.edges[key] = tally.edges.get(key, 0) + times
    tally.starts[seq[0][0]] += times
    tally.ends[seq[-1][0]] += times
    tally.total += times
    tally.most = max(tally.most, len(seq))


def _check_step(seq: list, j: int, nodes: dict, head: _Head, sw: str) -> tuple[str, str, str]:
    """The j-th step of a sequence, [action, trigger, relation, next]; (action, trigger, next)."""
    step = seq[j]
    if not isinstance(step, list) or len(step) != 4 or not all(isinstance(x, str) for x in step):
        raise ModelError("expected [action, trigger, relation, next]", field=sw)
    a, t, r, nxt = step
    if a not in nodes:
        raise ModelError(f"unknown node {token(a)}", field=sw)
    if t not in head.triggers:
        raise ModelError(f"trigger {token(t)} is neither a transition nor {TIMEOUT}", field=sw)
    if r not in head.names:
        raise ModelError(f"unknown relation {token(r)} for relations {head.relations!r}", field=sw)
    if t != TIMEOUT and r == NONE:
        raise ModelError(f"a step triggered by {t} needs a relation, got {NONE!r}", field=sw)
    last = len(seq) - 1
    want = seq[j + 1][0] if j < last and isinstance(seq[j + 1], list) and seq[j + 1] else END
    if nxt != want:
        raise ModelError(f"next action {token(nxt)}, expected {token(want)} "
                         f"({'the end' if j == last else 'the following step'})", field=sw)
    return a, t, nxt


def _check_sequences_agree(tally: _Tally, nodes: dict, totals: _NodeTotals,
                           edges: dict[tuple[str, str, str], int], head: _Head, where: str) -> None:
    """The sequences count the demonstrations, `longest`, each node's occurrences, starts
    and endings, and each edge's steps."""
    if tally.total != head.demos:
        raise ModelError(f"counts disagree: the sequences count {tally.total} demonstrations, "
                         f"expected {head.demos}", field=f"{where}.sequences")
    if tally.most != head.longest:
        raise ModelError(f"counts disagree: the longest sequence has {tally.most} decisions, "
                         f"expected {head.longest}", field=f"{where}.longest")
    for label, nd in nodes.items():
        for got, want, what in ((tally.steps_of[label], totals.occurrences[label], "occurrences"),
                                (tally.starts[label], nd["start"], "starts"),
                                (tally.ends[label], nd["terminal"], "endings")):
            if got != want:
                raise ModelError(f"counts disagree: the sequences have {got} {what} of {label}, "
                                 f"the node {want}", field=f"{where}.nodes.{label}")
    seen = tally.edges
    if seen != edges:
        key = min(set(seen) ^ set(edges) or {k for k in seen if seen[k] != edges[k]})
        raise ModelError(f"counts disagree: the sequences step {key[0]} -> {key[1]} on {key[2]} "
                         f"{seen.get(key, 0)} times, the edges {edges.get(key, 0)}",
                         field=f"{where}.edges")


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
    """What `PerceptionCounts.from_dict` reads, checked: numbers finite and in range, and
    each label's counts (`_check_label_counts`)."""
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
    for label, ld in labels.items():
        _check_label_counts(label, ld, transitions, f"{where}.labels.{label}")


def _check_label_counts(label: Any, ld: Any, transitions: set[str], w: str) -> None:
    """One transition's durations: one to `LOW` lowest, in increasing order, the longest
    at least those, and a histogram (`_check_histogram`)."""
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
    _check_histogram(ld["hist"], n, float(low[0]), high, f"{w}.hist")


def _check_histogram(hist: Any, n: int, shortest: float, longest: float, w: str) -> None:
    """[[bin, count], ...]: each bin once, between the bins of the shortest and the longest
    duration, the counts adding up to `n`."""
    if not isinstance(hist, list):
        raise ModelError("expected a list of [bin, count]", field=w)
    bin_of = PerceptionCounts()._bin
    lo_bin, hi_bin = bin_of(shortest), bin_of(longest)
    bins, total = set(), 0
    for k, item in enumerate(hist):
        hw = f"{w}[{k}]"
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
        raise ModelError(f"counts disagree: the histogram counts {total}, expected {n}", field=w)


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
