"""The learned perception model as data: per transition label, how long its responses last
and where they begin, and what the filter derives from it (see `tcg_bt.perception`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

from ..limits import MAX_INT_DIGITS

QUANTILES = (0.0, 0.1, 0.25, 0.5, 0.75, 0.9, 1.0)
MERGE_FRACTION = 0.5   # pieces closer than this fraction of the learned gap are one response
MAX_DROPOUT = 0.5      # ... and never further apart than this (s)
LOW = 5                # the lowest durations whose spacing sets the margin
CONFIDENT = 0.75       # however confident perception is, a detection lasts this share of the gate
SPREAD = 1.75          # a new person's shortest response may fall this many sd of the training
                       # log-durations below the shortest seen (people differ in pace)
PACE = 3.0             # room for a person three times quicker than the quickest in training:
                       # no gate is above the shortest response seen divided by PACE
DOUBTFUL = 0.5         # a short response is weak only when perception doubted it this much
MIN_GATED = 20         # fewer responses of a label than this: a new one falls below the shortest
                       # with probability 1/(n + 1) or more, so the label is not gated


@dataclass(frozen=True)
class LabelPerception:
    """Perception statistics of one transition label (durations in seconds)."""

    count: int                          # responses seen in training
    durations: tuple[float, ...]        # duration quantiles at QUANTILES (min ... max)
    margin: float                       # how far below the minimum a real response may fall
    gap: float | None = None            # shortest gap between two distinct responses
    floor: float = 0.0                  # learned through perception (`fragment_floor`): shorter
                                        # detections were fragments the teacher ignored
    evidence: tuple[float, float] = (0.0, 0.0)   # (acted on, ignored) detections it was learned from
    onset_floors: tuple[float, float] = (0.0, 0.0)  # the floor of detections begun during the robot
                                        # action, and after it, where their evidence shows one
    onsets: tuple[tuple[str, float, float, int], ...] = ()   # per robot action answered: the
                                        # earliest and latest onset since it began, and how many

    @property
    def minimum(self) -> float:
        return self.durations[0]

    @property
    def gate(self) -> float:
        """A detection counts as a response once it has lasted this long: the minimum less
        the margin, and never more than the minimum / `PACE` (a person three times quicker
        than the quickest in training is still heard); at least the `floor` learned from
        the fragments the teacher ignored."""
        return max(self.floor, 0.0, min(self.minimum - self.margin, self.minimum / PACE))

    @property
    def doubt(self) -> float:
        """A response shorter than this is *weak*: real, perhaps, but it does not end the
        listening on its own. The lower quartile in training; for a label seen fewer than
        `MIN_GATED` times, the shortest seen (a real response falls below it with
        probability 1/(n + 1), below a quartile of a few with much more)."""
        return self.durations[2] if self.count >= MIN_GATED else self.durations[0]

    def required(self, confidence: float | None = None, during: bool | None = None) -> float:
        """The gate, moved by a confidence in [0, 1] when perception gives one; with `during`
        (the detection began while the robot action was going on, or after it), the floor
        learned for that onset where its detections showed one (`onset_floor`)."""
        floor = self.floor if during is None else self.onset_floor(during)
        if confidence is None or not math.isfinite(confidence):
            return self.gate if during is None else max(floor, self._plain_gate)
        c = min(1.0, max(0.0, confidence))
        return max(floor, min(max(CONFIDENT * self._plain_gate if during is not None else
                                  CONFIDENT * self.gate, self.minimum - 2.0 * c * self.margin),
                              self.minimum / PACE if c >= 0.5 else math.inf))

    @property
    def _plain_gate(self) -> float:
        return max(0.0, min(self.minimum - self.margin, self.minimum / PACE))

    def onset_floor(self, during: bool) -> float:
        """The floor of a detection begun during the robot action (`during`) or after it:
        learned apart where the evidence of that onset showed one, else `floor`."""
        own = self.onset_floors[0 if during else 1]
        return own if own else self.floor

    @property
    def out_of_place(self) -> float:
        """A detection begun where no response to its action began in training must last
        this long (at least the gate): the label's `doubt`, its lower quartile. A
        fragment falls anywhere in and after the action; a real response begins where
        they began, and a quick person's still does."""
        return max(self.gate, self.doubt)

    def merge_below(self, max_dropout: float = MAX_DROPOUT) -> float:
        """Same-label pieces closer than this are pieces of one response."""
        return min(max_dropout, 0.0 if self.gap is None else MERGE_FRACTION * self.gap)


@dataclass(frozen=True)
class PerceptionModel:
    labels: dict[str, LabelPerception] = field(default_factory=dict)
    max_dropout: float = MAX_DROPOUT    # longest dropout inside one response (s)
    calibrated: int = 0                 # clean demonstrations it was calibrated on (`calibrate`);
                                        # 0: learned with the TCG from its training demonstrations
    turns: tuple[tuple[str, int, int], ...] = ()   # per robot action: its occurrences answered
                                        # by a response, and those answered by two or more

    def get(self, label: str) -> LabelPerception | None:
        return self.labels.get(label)

    def onsets(self, action: str) -> tuple[float, float, int] | None:
        """Where the responses to `action` began in training, whatever their label (a
        person's timing is the person's, not the label's): the earliest and latest onset
        since it began, and how many; None when none were seen."""
        cache = self.__dict__.setdefault("_onsets", {})
        if action not in cache:
            found = [(lo, hi, n) for p in self.labels.values() for a, lo, hi, n in p.onsets
                     if a == action]
            cache[action] = (min(f[0] for f in found), max(f[1] for f in found),
                             sum(f[2] for f in found)) if found else None
        return cache[action]

    def one_at_a_time(self, action: str | None) -> bool:
        """Whether `action` was answered by one response at a time in training: at least
        `MIN_GATED` of its occurrences answered, and no robot action ever answered by two
        responses (a person's habit of a second response during the first is the
        person's, not the action's). Then of two responses to it at most one is real, and
        a short one yields to one that is not (`weak`)."""
        if any(two for _, _, two in self.turns):
            return False
        return any(a == action and n >= MIN_GATED for a, n, _ in self.turns)

    def window(self, label: str, action: str | None) -> tuple[float, float] | None:
        """Where a response of `label` to `action` may begin, in seconds since it began:
        the earliest and latest onset of the responses to it, widened by the label's
        margin and by `PACE` (room for a person three times quicker or slower than any in
        training, as the gate leaves: on clean input the window never drops an answer);
        None when fewer than `MIN_GATED` responses to it were seen (a new one falls outside
        the range of n with probability 2/(n + 1)) or the label has no statistics."""
        stats = self.labels.get(label)
        seen = None if action is None or stats is None else self.onsets(action)
        if seen is None or seen[2] < MIN_GATED:
            return None
        return (min(seen[0] - stats.margin, seen[0] / PACE), max(seen[1] + stats.margin, seen[1] * PACE))

    def in_place(self, label: str, action: str | None, since: float, during: bool = True
                 ) -> bool | None:
        """Whether a detection of `label` begun `since` seconds after `action` began
        (`during` it, or after it ended) begins where responses to it began in training:
        not before the window, nor later in the action than the window. After the action
        ended any onset is in place (people answer after very different delays). None:
        no window to judge by."""
        w = self.window(label, action)
        if w is None:
            return None
        return w[0] <= since and (since <= w[1] or not during)

    def merge(self, label: str) -> float:
        stats = self.labels.get(label)
        return 0.0 if stats is None else stats.merge_below(self.max_dropout)

    def describe(self) -> str:
        source = f"calibrated on {self.calibrated} clean demonstrations" if self.calibrated \
            else "from training"
        lines = [f"perception (per transition label, {source}; dropouts up to "
                 f"{self.max_dropout:.2f} s):"]
        for a, n, two in self.turns:
            lines.append(f"  {a} answered {n} times, {two} of them by two responses or more"
                         + ("; a short response to it yields to one that is not"
                            if self.one_at_a_time(a) else ""))
        for label, p in sorted(self.labels.items()):
            q = p.durations
            gap = "-" if p.gap is None else f"{p.gap:.2f} s"
            lines.append(f"  {label:<10} seen {p.count:>5}  duration min {q[0]:.2f} / median "
                         f"{q[3]:.2f} / max {q[-1]:.2f} s  margin {p.margin:.2f} s  gate "
                         f"{p.gate:.2f} s  shortest gap {gap}  merge below "
                         f"{p.merge_below(self.max_dropout):.2f} s")
            if any(p.evidence):
                lines.append(f"  {'':<10} through perception: {p.evidence[0]:g} detections the "
                             f"teacher acted on, {p.evidence[1]:g} ignored; "
                             + (f"shorter than {p.floor:.2f} s is a fragment" if p.floor
                                else "no floor"))
                if any(p.onset_floors):
                    lines.append(f"  {'':<10} by onset against the robot action: begun during it "
                                 f"{p.onset_floor(True):.2f} s, after it {p.onset_floor(False):.2f} s")
            elif p.floor:
                lines.append(f"  {'':<10} shorter than {p.floor:.2f} s is a fragment")
            for a, lo, hi, n in p.onsets:
                w = self.window(label, a)
                lines.append(f"  {'':<10} after {a}: {n} began {lo:.2f}-{hi:.2f} s into it"
                             + (f"; begun before {w[0]:.2f} s or later than {w[1]:.2f} s while it "
                                f"goes on (of any label), a detection must last "
                                f"{p.out_of_place:.2f} s" if w else " (too few to judge by)"))
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        out = {"max_dropout": self.max_dropout, "labels": {
            label: {"count": p.count, "durations": [round(x, 6) for x in p.durations],
                    "margin": round(p.margin, 6), "gap": None if p.gap is None else round(p.gap, 6),
                    **({"floor": round(p.floor, 6), "evidence": [round(x, 6) for x in p.evidence]}
                       if p.floor or any(p.evidence) else {}),
                    **({"onset_floors": [round(x, 6) for x in p.onset_floors]}
                       if any(p.onset_floors) else {}),
                    **({"onsets": [[a, round(lo, 6), round(hi, 6), n] for a, lo, hi, n in p.onsets]}
                       if p.onsets else {})}
            for label, p in sorted(self.labels.items())}}
        if self.calibrated:
            out["calibrated"] = self.calibrated
        if self.turns:
            out["turns"] = [[a, n, two] for a, n, two in self.turns]
        return out

    @classmethod
    def from_dict(cls, d: Any, where: str = "perception") -> "PerceptionModel":
        """Raises ValueError(field, reason) on anything malformed (model.py names the file)."""
        if not isinstance(d, dict):
            raise ValueError(where, "expected a mapping")
        dropout = d.get("max_dropout", MAX_DROPOUT)
        if not _number(dropout) or dropout < 0:
            raise ValueError(f"{where}.max_dropout", "expected a number >= 0")
        calibrated = d.get("calibrated", 0)
        if not isinstance(calibrated, int) or isinstance(calibrated, bool) or calibrated < 0:
            raise ValueError(f"{where}.calibrated", "expected an integer >= 0")
        raw = d.get("labels")
        if not isinstance(raw, dict):
            raise ValueError(f"{where}.labels", "expected a mapping")
        labels = {str(label): _label_from_dict(p, f"{where}.labels.{label}")
                  for label, p in raw.items()}
        raw_turns = d.get("turns", [])
        if not isinstance(raw_turns, list) or not all(
                isinstance(t, list) and len(t) == 3 and isinstance(t[0], str)
                and all(_count(x) for x in t[1:])
                and t[2] <= t[1] for t in raw_turns):
            raise ValueError(f"{where}.turns", "expected [[action, answered, by two or more], ...]")
        return cls(labels, float(dropout), calibrated, tuple((t[0], t[1], t[2]) for t in raw_turns))


def _label_from_dict(p: Any, w: str) -> LabelPerception:
    """One label's perception (`PerceptionModel.from_dict`), each field checked in order."""
    if not isinstance(p, dict):
        raise ValueError(w, "expected a mapping")
    count = p.get("count")
    if not _count(count, 1):
        raise ValueError(f"{w}.count", "expected an integer >= 1")
    durs = p.get("durations")
    if not isinstance(durs, list) or len(durs) != len(QUANTILES) \
            or not all(_number(x) and x >= 0 for x in durs) \
            or any(a > b for a, b in zip(durs, durs[1:])):
        raise ValueError(f"{w}.durations", f"expected {len(QUANTILES)} increasing numbers >= 0")
    margin = p.get("margin")
    if not _number(margin) or margin < 0:
        raise ValueError(f"{w}.margin", "expected a number >= 0")
    gap = p.get("gap")
    if gap is not None and (not _number(gap) or gap < 0):
        raise ValueError(f"{w}.gap", "expected a number >= 0 or null")
    floor = p.get("floor", 0.0)
    if not _number(floor) or floor < 0:
        raise ValueError(f"{w}.floor", "expected a number >= 0")
    evidence = _pair(p.get("evidence", [0.0, 0.0]), f"{w}.evidence",
                     "expected [acted, ignored], two numbers >= 0")
    onset = _pair(p.get("onset_floors", [0.0, 0.0]), f"{w}.onset_floors",
                  "expected [during, after], two numbers >= 0")
    raw_onsets = p.get("onsets", [])
    if not isinstance(raw_onsets, list) or not all(
            isinstance(o, list) and len(o) == 4 and isinstance(o[0], str)
            and _number(o[1]) and _number(o[2]) and o[1] <= o[2] and _count(o[3], 1)
            for o in raw_onsets):
        raise ValueError(f"{w}.onsets", "expected [[action, earliest, latest, count], ...]")
    onsets = tuple((o[0], float(o[1]), float(o[2]), o[3]) for o in raw_onsets)
    return LabelPerception(count, tuple(float(x) for x in durs), float(margin),
                           None if gap is None else float(gap), float(floor), evidence, onset,
                           onsets)


def _pair(v: Any, field: str, expected: str) -> tuple[float, float]:
    """Two numbers >= 0, as floats, or ValueError(field, expected)."""
    if not isinstance(v, list) or len(v) != 2 or not all(_number(x) and x >= 0 for x in v):
        raise ValueError(field, expected)
    return float(v[0]), float(v[1])


def _count(x: Any, lo: int = 0) -> bool:
    """An int (not a bool) from `lo` that the model file can hold (`limits.MAX_INT_DIGITS`
    digits: a larger one would be written and then refused when read)."""
    return isinstance(x, int) and not isinstance(x, bool) and lo <= x < 10 ** MAX_INT_DIGITS


def _number(x: Any) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def _quantile(xs: list[float], q: float) -> float:
    """Nearest-rank quantile of a sorted list (deterministic, no interpolation)."""
    return xs[min(len(xs) - 1, max(0, math.ceil(q * len(xs)) - 1))] if q > 0 else xs[0]
