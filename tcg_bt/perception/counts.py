"""Counting the perception model: per label, the responses' durations and onsets, the turns,
and, learned through perception, the fragment floors the teacher's recordings show; the
counts merge (`PerceptionCounts`, as `tcg_bt.learning.statistics` does for the TCG)."""
from __future__ import annotations

import heapq
import math
import operator
from bisect import bisect_right
from collections import Counter
from itertools import repeat
from typing import Any, Iterable

from .learned import LOW, MAX_DROPOUT, MIN_GATED, QUANTILES, SPREAD, LabelPerception, PerceptionModel


def learn_perception(demos: Iterable[Any], transitions: Iterable[str] = (), tolerance: float = 0.05,
                     max_dropout: float = MAX_DROPOUT) -> "PerceptionModel | None":
    """Per transition label: durations, margin and shortest gap (see the module docstring);
    None when the demonstrations have no responses. Learning counts the same thing with the
    rest of its statistics (`PerceptionCounts`, merged exactly by `tcg-bt learn --update`)."""
    counts = PerceptionCounts(max_dropout)
    labels = set(transitions)
    for d in demos:
        counts.add(d, labels)
    return counts.model(tolerance)


# --- learned through perception (`tcg_bt.learning.fit` with statistics counted `perceived`) ---
REAL_COST = 2.0      # dropping a response the teacher acted on costs as much as keeping this many
                     # fragments the teacher ignored (a lost answer costs a whole session)
MIN_IGNORED = 3      # fewer ignored detections of a label than this: no floor (a clean set has none)
CLEAN_WEIGHT = 5     # a response of a clean recording (`--perception-from`) weighs as this many
                     # detections the teacher acted on; a label with fewer than MIN_GATED clean
                     # responses also takes the other labels' clean durations (weight 1 each):
                     # one recogniser, one pace of fragments


def bin_edge(b: int) -> float:
    """The shortest duration of histogram bin `b` (`PerceptionCounts`)."""
    return 0.0 if b < 0 else PerceptionCounts.BASE * PerceptionCounts.RATIO ** b


def fragment_floor(acted: dict[int, float], ignored: dict[int, float]) -> int | None:
    """The histogram bin from which a detection is a response. The threshold that keeps
    the fewest ignored detections plus `REAL_COST` times the acted-on ones it drops lies
    between the longest ignored detection it drops and the shortest detection it keeps;
    the floor is their geometric midpoint (a new person's response may be shorter than any
    acted on, a new fragment longer than any ignored). None (no floor) with fewer than
    `MIN_IGNORED` ignored or when dropping nothing is best; never above every detection.
    Per label, on counts: the same whatever order they were added in."""
    if sum(ignored.values()) < MIN_IGNORED:
        return None
    bins = sorted(set(acted) | set(ignored))
    above_ignored = sum(ignored.values())
    below_acted = 0.0
    best, best_cost = None, above_ignored
    for b in bins:          # threshold at b: keep bins >= b
        cost = above_ignored + REAL_COST * below_acted
        if cost < best_cost - 1e-9:
            best, best_cost = b, cost
        above_ignored -= ignored.get(b, 0.0)
        below_acted += acted.get(b, 0.0)
    if best is not None:
        dropped = max(b for b in bins if b < best)
        best = (dropped + 1 + best) // 2
    valley = _gap_floor(acted, ignored, bins)
    if valley is not None and (best is None or valley > best):
        best = valley
    return best


GAP = 8     # histogram bins (a factor 1.1^8 = 2.1 in duration): the width of the valley looked for


def _gap_floor(acted: dict[int, float], ignored: dict[int, float], bins: list[int]) -> int | None:
    """Fragments the teacher ignored, and some the teacher's action happened to agree with
    (a fragment where the real response was missed), below a valley in the durations, real
    responses above it: the threshold where a window of `GAP` bins holds the fewest
    detections, among those below which the ignored are at least half as many as the
    acted-on and above which the acted-on are at least twice those below (the lowest of
    equals, in the middle of an empty stretch). None when there is no such threshold."""
    weight = {b: acted.get(b, 0.0) + ignored.get(b, 0.0) for b in bins}
    best = None
    for b in range(bins[0] + 1, bins[-1] + 1):
        ign_below = sum(w for x, w in ignored.items() if x < b)
        act_below = sum(w for x, w in acted.items() if x < b)
        act_above = sum(w for x, w in acted.items() if x >= b)
        if ign_below < MIN_IGNORED or 2 * ign_below < act_below or act_above < 2 * act_below:
            continue
        crowd = sum(w for x, w in weight.items() if b - GAP // 2 <= x < b + GAP // 2)
        if best is None or crowd < best[0] - 1e-9:
            best = (crowd, b, b)
        elif abs(crowd - best[0]) <= 1e-9 and b == best[2] + 1:
            best = (crowd, best[1], b)       # the same empty stretch goes on
    return None if best is None else (best[1] + best[2]) // 2


def clean_evidence(clean: "PerceptionCounts | None", labels: Iterable[str]
                   ) -> dict[str, dict[int, float]]:
    """Per label, the acted-on weight of clean recordings' durations (`CLEAN_WEIGHT`, pooled
    across labels for a label with few clean responses, or none)."""
    if clean is None or not clean.n:
        return {}
    pooled: dict[int, float] = {}
    for h in clean.hist.values():
        for b, c in h.items():
            pooled[b] = pooled.get(b, 0.0) + c
    out = {}
    for label in sorted(set(labels) | set(clean.n)):
        own = clean.hist.get(label, {})
        h = {b: CLEAN_WEIGHT * c for b, c in own.items()}
        if clean.n.get(label, 0) < MIN_GATED:
            for b, c in pooled.items():
                if c - own.get(b, 0):
                    h[b] = h.get(b, 0.0) + c - own.get(b, 0)
        out[label] = h
    return out


def calibrate(model: Any, demos: Iterable[Any]) -> Any:
    """`model` with its perception model learned from `demos` instead: a few clean
    (hand-checked) recordings of the task. Real demonstrations are recorded through the
    robot's own recogniser, and learned from them the perception model takes the shortest
    fragment for the shortest response, so the gate hardly stops anything; the TCG itself
    is still learned from those recordings, as the robot will perceive them.

    Raises `InputError` when the recordings have no response of the model's labels."""
    import dataclasses
    from ..errors import InputError
    dropout = model.perception.max_dropout if model.perception is not None else MAX_DROPOUT
    counts, n = PerceptionCounts(dropout), 0
    labels = set(model.transitions)
    for d in demos:
        counts.add(d, labels)
        n += 1
    clean = counts.model(model.tolerance)
    if clean is None:
        raise InputError(f"no responses of the model's transition labels "
                         f"({', '.join(model.transitions)}) to calibrate on",
                         field="--perception-from")
    return dataclasses.replace(model, perception=dataclasses.replace(clean, calibrated=n))


class PerceptionCounts:
    """What the perception model is learned from, as counts that merge exactly in any order:
    per label the number of responses, the five shortest durations, the longest, a
    histogram of durations in 10 % wide bins (for the quantiles shown), the shortest gap
    to the next response of the label; the shortest gap between any two responses; per
    robot action and label the earliest and latest onset since the action began, and how
    many (`onsets`; None for counts kept before onsets were counted).

    `complete` is False for statistics kept before perception was counted: the model
    learned from them has no perception model (better none than one from part of the data).
    """

    BASE, RATIO = 0.001, 1.1     # histogram bin k holds durations in BASE·RATIO^[k, k+1)

    def __init__(self, max_dropout: float = MAX_DROPOUT, complete: bool = True):
        self.max_dropout, self.complete = max_dropout, complete
        self.n: dict[str, int] = {}
        self.lowest: dict[str, list[float]] = {}
        self.highest: dict[str, float] = {}
        self.hist: dict[str, dict[int, int]] = {}
        self.same_gap: dict[str, float] = {}
        self.any_gap = math.inf
        # (robot action, label) -> [earliest, latest, count] of the onsets of the responses to
        # it (the latest robot action begun at or before the response), since it began; None
        # for counts kept before onsets were counted (then no window is learned)
        self.onsets: dict[tuple[str, str], list] | None = {}
        # robot action -> [its occurrences answered by a response, those answered by two or
        # more]; None like `onsets`
        self.turns: dict[str, list] | None = {}

    def _bin(self, d: float) -> int:
        return -1 if d < self.BASE else int(math.floor(math.log(d / self.BASE) / math.log(self.RATIO)))

    def _duration(self, label: str, d: float) -> None:
        self.n[label] = self.n.get(label, 0) + 1
        low = self.lowest.setdefault(label, [])
        if len(low) < LOW or d < low[-1]:
            low.append(d)
            low.sort()
            del low[LOW:]
        self.highest[label] = max(d, self.highest.get(label, d))
        h = self.hist.setdefault(label, {})
        b = self._bin(d)
        h[b] = h.get(b, 0) + 1

    def onset(self, action: str, label: str, since: float) -> None:
        """One response of `label` begun `since` seconds after `action` began."""
        if self.onsets is None:
            return
        w = self.onsets.get((action, label))
        if w is None:
            self.onsets[(action, label)] = [since, since, 1]
        else:
            w[0], w[1], w[2] = min(w[0], since), max(w[1], since), w[2] + 1

    def turn(self, action: str, responses: int) -> None:
        """One occurrence of `action` answered by `responses` (>= 1) responses."""
        if self.turns is None:
            return
        t = self.turns.setdefault(action, [0, 0])
        t[0] += 1
        t[1] += responses >= 2

    def add(self, demo: Any, labels: set[str] | None = None) -> None:
        """Count one demonstration's responses (its transition actions)."""
        obs = _merged(sorted((a.start, a.end, a.label) for a in demo.actions
                             if a.transition and (not labels or a.label in labels)),
                      self.max_dropout)
        if self.onsets is not None and obs:
            robot = sorted(((a.start, i, a.label) for i, a in enumerate(demo.actions)
                            if not a.transition), key=lambda x: x[0])
            rstarts = [r[0] for r in robot]
            answered: Counter = Counter()
            for s, _e, label in obs:
                k = bisect_right(rstarts, s) - 1
                if k >= 0:
                    self.onset(robot[k][2], label, s - rstarts[k])
                    answered[k] += 1
            for k, c in answered.items():
                self.turn(robot[k][2], c)
        last_end: dict[str, float] = {}
        prev_end = -math.inf
        count, lowest, highest, hist = self.n, self.lowest, self.highest, self.hist
        base, log_ratio, log = self.BASE, math.log(self.RATIO), math.log
        for s, e, label in obs:
            d = e - s       # `_duration`, written out (this runs once per response of a corpus)
            count[label] = count.get(label, 0) + 1
            low = lowest.get(label)
            if low is None:
                low = lowest[label] = []
            if len(low) < LOW or d < low[-1]:
                low.append(d)
                low.sort()
                del low[LOW:]
            high = highest.get(label)
            highest[label] = d if high is None else max(d, high)
            h = hist.get(label)
            if h is None:
                h = hist[label] = {}
            b = -1 if d < base else int(math.floor(log(d / base) / log_ratio))
            h[b] = h.get(b, 0) + 1
            if label in last_end and s >= last_end[label]:
                self.same_gap[label] = min(self.same_gap.get(label, math.inf), s - last_end[label])
            if s >= prev_end:
                self.any_gap = min(self.any_gap, s - prev_end)
            prev_end = max(prev_end, e)
            last_end[label] = max(e, last_end.get(label, -math.inf))

    def add_durations(self, label: str, durations) -> None:
        """`add`'s count of many responses of one label at once (`tcg_bt.learning.plan_counting`): the
        same counts, lowest, highest and histogram as adding them one by one."""
        if not durations:
            return
        self.n[label] = self.n.get(label, 0) + len(durations)
        self.lowest[label] = sorted(self.lowest.get(label, []) + heapq.nsmallest(LOW, durations))[:LOW]
        high = max(durations)
        self.highest[label] = high if label not in self.highest else max(high, self.highest[label])
        h = self.hist.setdefault(label, {})
        base, log_ratio = self.BASE, math.log(self.RATIO)
        # `add`'s bin of each, log(d / base) / log_ratio floored, made by maps in C
        bins = Counter(map(math.floor, map(operator.truediv, map(math.log, map(
            operator.truediv, filter(base.__le__, durations), repeat(base))), repeat(log_ratio))))
        below = sum(map(base.__gt__, durations))
        if below:
            bins[-1] = below
        for b, c in bins.items():
            h[b] = h.get(b, 0) + c

    def merged(self, other: "PerceptionCounts") -> "PerceptionCounts":
        out = PerceptionCounts(self.max_dropout, self.complete and other.complete
                               and self.max_dropout == other.max_dropout)
        for label in sorted(set(self.n) | set(other.n)):
            out.n[label] = self.n.get(label, 0) + other.n.get(label, 0)
            out.lowest[label] = sorted(self.lowest.get(label, []) + other.lowest.get(label, []))[:LOW]
            out.highest[label] = max(x for x in (self.highest.get(label), other.highest.get(label))
                                     if x is not None)
            h = dict(self.hist.get(label, {}))
            for b, c in other.hist.get(label, {}).items():
                h[b] = h.get(b, 0) + c
            out.hist[label] = h
        for label in set(self.same_gap) | set(other.same_gap):
            out.same_gap[label] = min(self.same_gap.get(label, math.inf),
                                      other.same_gap.get(label, math.inf))
        out.any_gap = min(self.any_gap, other.any_gap)
        if self.onsets is None or other.onsets is None:
            out.onsets = None
        else:
            out.onsets = {k: list(v) for k, v in self.onsets.items()}
            for k, (lo, hi, n) in other.onsets.items():
                w = out.onsets.get(k)
                out.onsets[k] = [lo, hi, n] if w is None else [min(w[0], lo), max(w[1], hi), w[2] + n]
        if self.turns is None or other.turns is None:
            out.turns = None
        else:
            out.turns = {a: list(t) for a, t in self.turns.items()}
            for a, (n, two) in other.turns.items():
                t = out.turns.setdefault(a, [0, 0])
                t[0], t[1] = t[0] + n, t[1] + two
        return out

    def _quantile(self, label: str, q: float) -> float:
        lo, hi = self.lowest[label][0], self.highest[label]
        if q <= 0:
            return lo
        if q >= 1:
            return hi
        rank, seen = max(1, math.ceil(q * self.n[label])), 0
        for b in sorted(self.hist[label]):
            seen += self.hist[label][b]
            if seen >= rank:
                mid = 0.0 if b < 0 else self.BASE * self.RATIO ** (b + 0.5)
                return min(hi, max(lo, mid))
        return hi

    def _log_sd(self, label: str) -> float:
        """Standard deviation of log-durations, read off the histogram's bins (the same
        figure whatever order the counts were merged in)."""
        bins = sorted(self.hist[label].items())
        n = sum(c for _, c in bins)
        if n < 2:
            return 0.0
        xs = [((b + 0.5) if b >= 0 else -1.0, c) for b, c in bins]     # in units of log(RATIO)
        mu = sum(x * c for x, c in xs) / n
        var = sum(c * (x - mu) ** 2 for x, c in xs) / (n - 1)
        return math.sqrt(var) * math.log(self.RATIO)

    def model(self, tolerance: float = 0.05) -> "PerceptionModel | None":
        if not self.complete or not self.n:
            return None
        out = {}
        for label in sorted(self.n):
            n, low, hi = self.n[label], self.lowest[label], self.highest[label]
            q = [round(self._quantile(label, x), 6) for x in QUANTILES]
            for i in range(1, len(q)):           # monotone, whatever the bins' rounding
                q[i] = max(q[i], q[i - 1])
            if n >= MIN_GATED:    # three spacings of the lowest values, or the range / (n + 1),
                # or the spread of the people: the shortest less SPREAD sd of log-durations
                spread = low[0] * (1.0 - math.exp(-SPREAD * self._log_sd(label)))
                margin = max(2.0 * tolerance, 3.0 * (low[LOW - 1] - low[0]) / (LOW - 1),
                             (hi - low[0]) / (n + 1), spread)
            else:   # too few to tell how short a real one can be: no gate (merges still apply)
                margin = low[0]
            gap = self.same_gap.get(label, self.any_gap)
            onsets = tuple((a, round(lo, 6), round(hi, 6), c) for (a, lab), (lo, hi, c)
                           in sorted((self.onsets or {}).items()) if lab == label)
            out[label] = LabelPerception(n, tuple(q), round(margin, 6),
                                         None if not math.isfinite(gap) else round(gap, 6),
                                         onsets=onsets)
        turns = tuple((a, n, two) for a, (n, two) in sorted((self.turns or {}).items()))
        return PerceptionModel(out, self.max_dropout, turns=turns)

    def one_at_a_time(self) -> bool:
        """Whether no robot action was ever answered by two responses or more (a person's
        habit, not an action's: `PerceptionModel.one_at_a_time`); False where the turns were
        not counted (counts kept before them)."""
        return self.turns is not None and not any(two for _n, two in self.turns.values())

    def to_dict(self) -> dict[str, Any]:
        return {"max_dropout": self.max_dropout, "complete": self.complete,
                "any_gap": None if not math.isfinite(self.any_gap) else self.any_gap,
                "labels": {label: {"n": self.n[label], "lowest": list(self.lowest[label]),
                                   "highest": self.highest[label],
                                   "hist": [[b, c] for b, c in sorted(self.hist[label].items())],
                                   "gap": self.same_gap.get(label)}
                           for label in sorted(self.n)},
                "onsets": None if self.onsets is None else
                [[a, label, lo, hi, n] for (a, label), (lo, hi, n) in sorted(self.onsets.items())],
                "turns": None if self.turns is None else
                [[a, n, two] for a, (n, two) in sorted(self.turns.items())]}

    @classmethod
    def from_dict(cls, d: Any, where: str = "statistics.perception") -> "PerceptionCounts":
        """Raises ValueError(field, reason); None (statistics kept before perception was
        counted) gives counts that learn no perception model."""
        if d is None:
            return cls(complete=False)
        try:
            out = cls(float(d["max_dropout"]), bool(d["complete"]))
            gap = d.get("any_gap")
            out.any_gap = math.inf if gap is None else float(gap)
            for label, ld in dict(d["labels"]).items():
                label = str(label)
                out.n[label] = int(ld["n"])
                out.lowest[label] = sorted(float(x) for x in ld["lowest"])[:LOW]
                out.highest[label] = float(ld["highest"])
                out.hist[label] = {int(b): int(c) for b, c in ld["hist"]}
                if ld.get("gap") is not None:
                    out.same_gap[label] = float(ld["gap"])
                if out.n[label] < 1 or not out.lowest[label]:
                    raise ValueError
            raw = d.get("onsets")       # None or missing: counted before onsets were
            out.onsets = None if raw is None else {}
            for a, label, lo, hi, n in raw or ():
                lo, hi, n = float(lo), float(hi), int(n)
                if not (isinstance(a, str) and isinstance(label, str) and lo <= hi and n >= 1):
                    raise ValueError
                out.onsets[(a, label)] = [lo, hi, n]
            raw = d.get("turns")
            out.turns = None if raw is None or out.onsets is None else {}
            for a, n, two in raw if out.turns is not None else ():
                n, two = int(n), int(two)
                if not (isinstance(a, str) and 0 <= two <= n):
                    raise ValueError
                out.turns[a] = [n, two]
        except (KeyError, TypeError, ValueError, AttributeError, OverflowError):
            raise ValueError(where, "malformed perception statistics") from None
        return out


def _merged(obs: list[tuple[float, float, str]], dropout: float) -> list[tuple[float, float, str]]:
    """Same-label detections closer than `dropout` as one (what the run-time filter merges
    at most), so that the durations learned are those the gate will be compared with."""
    out: list[list] = []
    last: dict[str, list] = {}
    for s, e, label in obs:
        prev = last.get(label)
        if prev is not None and s - prev[1] < dropout:
            prev[1] = max(prev[1], e)
            continue
        item = [s, e, label]
        out.append(item)
        last[label] = item
    return sorted((s, e, label) for s, e, label in out)


