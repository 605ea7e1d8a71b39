"""Algorithm 1: learn a TCG (structure, temporal contexts, factored n-grams) from demonstrations.

1. Structure: one node per distinct robot action, edges {origin, destination,
   trigger} with a transition label or TIMEOUT as trigger; mean durations and waits.
2. Contexts: for each decision (after each robot action) the features of
   `tcg_bt.context`; role groups are the actions that are alternatives at one
   decision (they share an occurrence counter).
3. Per role group, the context (n-gram order) is the smallest feature subset at
   which the training decisions are unambiguous; ITR factoring then merges the
   values of each feature that never lead to different actions in a shared
   context; back-off tables drop the occurrence index first, then history.
"""
from __future__ import annotations

import gc
import itertools
import math
from collections import Counter, defaultdict
from typing import Iterable, Sequence

from .context import (BACKOFF_ORDER, END, FEATURES, TIMEOUT, latest_of, step_token,
                      trigger_and_relation, trigger_of)
from .demonstrations import Demonstration
from .errors import InputError
from .model import Edge, Group, Node, Table, TCGModel

MAX_CONTEXT = 4


def _mean(xs: Sequence[float], default: float = 0.0) -> float:
    return math.fsum(xs) / len(xs) if xs else default


class _UnionFind:
    def __init__(self) -> None:
        self.parent: dict[str, str] = {}

    def find(self, x: str) -> str:
        self.parent.setdefault(x, x)
        while self.parent[x] != x:
            self.parent[x] = self.parent[self.parent[x]]
            x = self.parent[x]
        return x

    def union(self, a: str, b: str) -> None:
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)


def learn(demos: Iterable[Demonstration], transitions: Iterable[str], tolerance: float = 0.05,
          relations: str = "allen", features: Sequence[str] = FEATURES,
          fallback: str | None = "auto", sources: Sequence[str] = ()) -> TCGModel:
    """Learn a TCG. The result does not depend on the order of `demos`.

    `relations="point"` and `features=("L", "T")` give the baselines of the experiments.
    """
    enabled = gc.isenabled()
    gc.disable()      # no cycles are made here; full collections only cost time on big sets
    try:
        return _learn(demos, transitions, tolerance, relations, features, fallback, sources)
    finally:
        if enabled:
            gc.enable()


def _learn(demos, transitions, tolerance, relations, features, fallback, sources) -> TCGModel:
    if tolerance < 0 or not math.isfinite(tolerance):
        raise InputError(f"tolerance must be a finite number >= 0, got {tolerance}", field="tolerance")
    demos = sorted(demos, key=lambda d: (d.source, d.name))
    if not demos:
        raise InputError("no demonstrations to learn from")
    transitions = tuple(sorted(set(transitions)))
    tol = tolerance

    # --- 1. structure -------------------------------------------------------------------
    durations: dict[str, list[float]] = defaultdict(list)
    timeouts: dict[str, list[float]] = defaultdict(list)
    gaps: dict[str, list[float]] = defaultdict(list)
    edge_waits: dict[tuple[str, str, str], list[float]] = defaultdict(list)
    starts: Counter = Counter()
    terminals: Counter = Counter()
    overlapped: Counter = Counter()   # a destination began while its trigger was still going on
    triggered: Counter = Counter()
    longest_obs = 0.0
    uf = _UnionFind()
    steps = []   # per demonstration: (label, T, R, H, next) of each decision, K comes later
    for d in demos:
        robot = [a for a in d.actions if not a.transition]
        obs = [a for a in d.actions if a.transition]
        starts[robot[0].label] += 1
        terminals[robot[-1].label] += 1
        for o in obs:
            longest_obs = max(longest_obs, o.end - o.start)
        previous = "START"
        demo_steps = []
        last_i = len(robot) - 1
        for i, a in enumerate(robot):
            durations[a.label].append(a.end - a.start)
            uf.find(a.label)
            nxt = robot[i + 1] if i < last_i else None
            before = nxt.start - tol if nxt is not None else math.inf
            trig = trigger_of(a, obs, before, tol)
            t, r = trigger_and_relation(a, trig, latest_of(obs, before), tol, relations)
            demo_steps.append((a.label, t, r, previous, nxt.label if nxt is not None else END))
            previous = step_token(a.label, t)
            if nxt is None:
                continue
            gaps[a.label].append(nxt.start - a.end)
            if trig is None:
                edge_waits[(a.label, nxt.label, TIMEOUT)].append(nxt.start - a.end)
                timeouts[a.label].append(nxt.start - a.end)
            else:
                edge_waits[(a.label, nxt.label, trig.label)].append(nxt.start - trig.end)
                triggered[a.label] += 1
                if nxt.start < trig.end - tol:
                    overlapped[a.label] += 1
        steps.append(demo_steps)
    # Role groups: the destinations of one origin are alternatives at one decision.
    dests: dict[str, set[str]] = defaultdict(set)
    for (o, dst, _), _w in edge_waits.items():
        dests[o].add(dst)
    for o, ds in dests.items():
        ds = sorted(ds)
        for x in ds[1:]:
            uf.union(ds[0], x)
    roots = sorted({uf.find(label) for label in durations})
    members = {r: tuple(sorted(label for label in durations if uf.find(label) == r)) for r in roots}
    group_index = {label: gi for gi, r in enumerate(roots) for label in members[r]}

    nodes = {}
    for label in sorted(durations):
        tos = timeouts[label] or gaps[label]
        nodes[label] = Node(label=label, duration=_mean(durations[label]), timeout=_mean(tos),
                            count=len(durations[label]), terminal=terminals[label],
                            start=starts[label], waits=overlapped[label] == 0,
                            group=group_index[label])
    edges = [Edge(o, dst, t, _mean(w), len(w)) for (o, dst, t), w in sorted(edge_waits.items())]
    trig_sets: dict[str, set[str]] = defaultdict(set)
    for (o, _dst, t) in edge_waits:
        trig_sets[o].add(t)

    # --- 2. decision contexts -----------------------------------------------------------
    examples: list[Counter] = [Counter() for _ in roots]  # per group: (feature tuple, target) -> n
    for demo_steps in steps:
        occurrence = [0] * len(roots)
        for label, t, r, h, target in demo_steps:
            g = group_index[label]
            occurrence[g] += 1
            # in the order of FEATURES: L, T, R, K, H
            examples[g][((label, t, r, str(occurrence[g]), h), target)] += 1

    # --- 3. context selection, ITR factoring, n-gram tables -------------------------------
    allowed = [f for f in FEATURES if f in features]
    groups = [_learn_group(members[r], examples[gi], allowed) for gi, r in enumerate(roots)]

    if fallback == "auto":
        fallback = next((n for n in nodes if n.upper() == "ABORT"), None)
    elif fallback is not None and fallback not in nodes:
        raise InputError(f"fallback {fallback!r} is not an action of the demonstrations", field="fallback")
    summary = {"demonstrations": len(demos),
               "longest": max(len(st) for st in steps),
               "sources": sorted(set(sources) or {d.source for d in demos if d.source})[:20]}
    return TCGModel(nodes=nodes, edges=edges, groups=groups, transitions=transitions,
                    tolerance=tolerance, relations=relations, fallback=fallback,
                    max_wait=round(max(2.0 * longest_obs, 5.0), 3), summary=summary)



def _project(examples: Counter, idx: Sequence[int], maps: Sequence[dict | None] = ()) -> dict:
    """Counts of next actions per projected context key."""
    table: dict[tuple, Counter] = defaultdict(Counter)
    for (values, target), n in examples.items():
        key = tuple(values[i] if not maps or maps[j] is None else maps[j][values[i]]
                    for j, i in enumerate(idx))
        table[key][target] += n
    return table


def _conflicts(table: dict) -> int:
    """Training decisions that the majority action of their context gets wrong."""
    return sum(sum(c.values()) - max(c.values()) for c in table.values())


def _choose(examples: Counter, allowed: Sequence[str]) -> tuple[tuple[str, ...], int]:
    best = None
    for size in range(0, min(MAX_CONTEXT, len(allowed)) + 1):
        for subset in itertools.combinations(allowed, size):
            idx = [FEATURES.index(f) for f in subset]
            c = _conflicts(_project(examples, idx))
            if c == 0:
                return subset, 0
            if best is None or c < best[1]:
                best = (subset, c)
    return best


def _factor(examples: Counter, subset: tuple[str, ...]) -> dict[str, dict[str, str]]:
    """ITR factoring: per feature, merge values that never lead to different actions
    in a context they share (features are factored one after the other)."""
    idx = [FEATURES.index(f) for f in subset]
    maps: list[dict | None] = [None] * len(subset)
    for j, _f in enumerate(subset):
        # majority action per (rest of the context, value of this feature)
        by_rest: dict[tuple, dict[str, str]] = defaultdict(dict)
        for key, counts in _project(examples, idx, maps).items():
            rest = key[:j] + key[j + 1:]
            by_rest[rest][key[j]] = max(sorted(counts), key=lambda a: counts[a])
        values = sorted({v[idx[j]] for v, _ in examples})
        behaviour = {v: {r: m[v] for r, m in by_rest.items() if v in m} for v in values}
        factors: list[list[str]] = []
        for v in values:
            for fac in factors:
                if all(_compatible(behaviour[v], behaviour[w]) for w in fac):
                    fac.append(v)
                    break
            else:
                factors.append([v])
        maps[j] = {v: str(fi) for fi, fac in enumerate(factors) for v in fac}
    return {f: maps[j] for j, f in enumerate(subset)}


def _compatible(a: dict, b: dict) -> bool:
    return all(b[r] == t for r, t in a.items() if r in b)


def _learn_group(members: tuple[str, ...], examples: Counter, allowed: Sequence[str]) -> Group:
    subset, ambiguous = _choose(examples, allowed)
    factors = _factor(examples, subset)
    chain = [subset]
    for f in BACKOFF_ORDER:
        if f in chain[-1]:
            chain.append(tuple(x for x in chain[-1] if x != f))
    tables = []
    for feats in chain:
        idx = [FEATURES.index(f) for f in feats]
        table = _project(examples, idx, [factors[f] for f in feats])
        tables.append(Table(tuple(feats), {k: dict(sorted(c.items())) for k, c in table.items()}))
    return Group(members=members, features=subset, factors=factors, tables=tables,
                 ambiguous=ambiguous)
