"""Algorithm 1's structure: role groups, the actions that are alternatives at one decision.

The destinations of one origin share a group, transitively (a union-find over the edges);
`tcg_bt.learning.fit` builds nodes, edges and waits on them, and the learning curve's
learnability (`tcg_bt.programs.curve`) groups a draw's actions the same way.
"""
from __future__ import annotations

import math
from collections import defaultdict
from typing import Iterable

from ..context import TIMEOUT
from ..model import Node

__all__ = ["UnionFind", "decides", "heard_alone", "nodes", "role_groups"]


class UnionFind:
    """Disjoint sets of labels; a set's root is its least label (a stable name)."""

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


def role_groups(labels: Iterable[str], edges: Iterable[tuple[str, str, str]]
                ) -> tuple[list[tuple[str, ...]], dict[str, int]]:
    """(members of each group, by their least label; label -> its group's index) of the
    actions `labels` given the edges (origin, destination, trigger): the destinations of
    one origin share a group, transitively; an action no edge joins is a group of its own."""
    uf = UnionFind()
    labels = list(labels)
    for label in labels:
        uf.find(label)
    dests: dict[str, set[str]] = {}
    for o, dst, _t in edges:
        dests.setdefault(o, set()).add(dst)
    for ds in dests.values():
        first, *rest = sorted(ds)
        for x in rest:
            uf.union(first, x)
    roots = sorted({uf.find(label) for label in labels})
    members = [tuple(sorted(label for label in labels if uf.find(label) == r)) for r in roots]
    return members, {label: gi for gi, group in enumerate(members) for label in group}


def nodes(stats, group_index: dict[str, int]) -> tuple[dict[str, Node], dict[str, set[str]]]:
    """(label -> `Node`, origin -> its destinations) of counted statistics: each node's mean
    duration, its listening window omega_n, whether the demonstrator waited for responses to
    end, and its role group (`group_index`, from `role_groups`)."""
    tol = stats.tolerance
    nstats = stats.nodes
    labels = sorted(nstats)
    dests: dict[str, set[str]] = defaultdict(set)
    awaited: dict[str, set[str]] = defaultdict(set)   # node -> the responses that triggered it
    for (o, dst, t) in stats.edges:
        dests[o].add(dst)
        if t != TIMEOUT:
            awaited[o].add(t)

    def listens(label: str) -> float:
        """omega_n. The robot listens at least as long as the demonstrator was seen waiting
        for an answer to begin; a node never seen timing out (every answer came quickly in a
        handful of demonstrations) listens as long as the nodes awaiting the same responses."""
        n = nstats[label]
        onset = n.onset if n.onset is not None else -math.inf
        wait = max((n.timeout if n.timeout.n else n.gap).mean(), onset + tol)
        if not n.timeout.n and n.late:
            # never seen timing out: the window is at least the latest onset M of n late
            # answers, estimated as M (n + 1) / n (the unbiased estimate of a uniform bound)
            wait = max(wait, onset * (n.late + 1) / n.late + tol)
        if not n.timeout.n and awaited[label]:
            alike = [nstats[m].timeout.mean() for m in labels
                     if m != label and nstats[m].timeout.n and awaited[m] & awaited[label]]
            wait = max([wait] + alike)
        return wait

    out = {}
    for label in labels:
        n = nstats[label]
        # the demonstrator waited for responses to end, most of the time
        waits = 2 * n.overlapped <= n.triggered
        window = listens(label)
        out[label] = Node(label=label, duration=n.duration.mean(), timeout=window,
                          count=n.duration.n, terminal=n.terminal, start=n.start,
                          waits=waits, group=group_index[label],
                          decides={} if waits else decides(n, window, tol,
                                                           heard_alone(stats, group_index, label)))
    return out, dests


def heard_alone(stats, group_index: dict[str, int], label: str) -> bool:
    """Whether a response to `label` is heard alone: its role group was triggered by one
    kind of response only (a second of the same kind during it is the same response to a
    recogniser), and no robot action was ever answered by two responses or more
    (`PerceptionCounts.one_at_a_time`)."""
    g = group_index[label]
    kinds = {t for (o, _d, t) in stats.edges if t != TIMEOUT and group_index.get(o) == g}
    return len(kinds) <= 1 and stats.perception.one_at_a_time()


def decides(n, window: float, tol: float, alone: bool) -> dict[str, float]:
    """`Node.decides` of a node that acts during responses (its `NodeStats`, its listening
    window omega_n, whether its responses are heard alone, `heard_alone`): per trigger, the
    mean wait from the response's onset (or the action's end, when later) to the next
    action. Only where the demonstrator decided on the responses: after one, the next action came sooner than after the window
    (by more than the tolerance; the packaging robot places an item when its PICK is done,
    whatever the inspection); and only where a response is heard alone (else a second one
    may still begin during the first: the demonstrator, who heard both, decided on the
    later, and the node listens for its window); none where the waits were not counted
    (statistics kept before them)."""
    triggered = n.gap.n - n.timeout.n
    if n.decided is None or not triggered or not alone:
        return {}
    after = (n.gap.total() - n.timeout.total()) / triggered
    if not after + tol < window:
        return {}
    return {t: max(0.0, w.mean()) for t, w in sorted(n.decided.items()) if w.n}
