"""A decision recorded through perception (`Turn`): what `learn(perceived=True)` counts.

A recording made through the robot's recogniser holds detections, not responses: some of
them are fragments the teacher ignored. So beside its steps, each distinct demonstration
is kept as its `Turn`s, each decision with every detection that could have triggered it,
and `tcg_bt.learning.perceived` re-derives the steps (`derive`) once it has judged which
detections to keep.
"""
from __future__ import annotations

from bisect import bisect_left
from collections import Counter
from typing import Any

from ..context import END, NONE, TIMEOUT
from ..errors import ModelError
from ..limits import token
from ..intervals import POINT, RELATIONS, relation_of
from ..perception import PerceptionCounts

# A detection: (label, relation R to the action, duration bin of `PerceptionCounts`, whether
# the next action began before it ended, and the bin of how long after both it and the action
# had ended the next action began: -1 at once or none; absent in statistics kept before issue
# 21), its duration as the filter merges it (same-label
# pieces closer than max_dropout). A decision as recorded through perception: (action, next
# action or END, the detection before the action began or None, the detections begun during
# the turn).
Detected = tuple[str, str, int, bool, int]
Turn = tuple[str, str, "Detected | None", "tuple[Detected, ...]"]

__all__ = ["Detected", "Turn", "derive", "read_turns", "turns_of"]


def turns_of(robot: list, obs: list, tol: float, point: bool, dropout: float) -> tuple:
    """The decisions of one demonstration as `Turn`s (as `Statistics.add` counts them), each
    detection a response as the run-time filter merges it: same-label pieces closer than
    `dropout`, never across the start of a robot action. Without any piece closer than that and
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

        def det(m: int) -> tuple[str, str, int, bool, int]:
            g = spans[m]
            r = relation_of(g[0], g[1], a.start, a.end, tol)
            # whether the next action began while it was still going on, and how long after
            # both it and the action had ended (a bin; -1: at once, or no next action)
            return (g[2], POINT[r] if point else r, bin_of(g[1] - g[0]),
                    nxt is not None and nxt.start < g[1] - tol,
                    -1 if nxt is None else bin_of(nxt.start - max(g[1], a.end)))
        p = min(j, k - 1)
        out.append((a.label, END if nxt is None else nxt.label, det(p) if p >= 0 else None,
                    tuple(det(m) for m in range(k, j + 1))))
    return tuple(out)


def derive(turns: tuple, keep) -> tuple:
    """The steps (`StepKey`s) of one demonstration's `Turn`s with only the detections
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


def read_turns(v: Any, stats: Any, where: str) -> Counter:
    """A kept `turns` block of `stats` (the `Statistics` read so far), checked: counts >= 1, known actions, triggers and relations,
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
                for lab, r, b, over, *wait in dets:     # wait: counted since issue 21
                    if lab not in stats.transitions or r not in names \
                            or isinstance(b, bool) or not isinstance(b, int) \
                            or not isinstance(over, bool) or len(wait) > 1 \
                            or any(isinstance(x, bool) or not isinstance(x, int) for x in wait):
                        raise ModelError(f"malformed detection [{token(lab)}, {token(r)}, "
                                         f"{token(b)}, {token(over)}"
                                         f"{''.join(', ' + token(x) for x in wait)}]", field=w)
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
