"""The perception filter at run time: merge, gate, hold and weak responses, from a learned
`PerceptionModel` (see `tcg_bt.perception`)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Iterable

from .learned import DOUBTFUL, PerceptionModel

# --- run time ------------------------------------------------------------------------------

@dataclass(eq=False)
class Response:
    """One response as the filter sees it: one or more merged pieces of one label.

    Looks like the selector's own observations (label, start, end, valid).
    """

    label: str
    start: float
    end: float | None
    valid: bool
    confidence: float | None = None
    during: bool | None = None          # began while the latest robot action went on (False:
                                        # after it ended; None: before it began)
    placed: bool | None = None          # began where responses to that action began in
                                        # training (None: nothing to judge by)
    action: str | None = None           # the robot action it answers (None: begun before it)
    state: str = "pending"              # pending | accepted | dropped
    pieces: dict = field(default_factory=dict)   # identity -> [start, end | None]
    listed: bool = False                # handed to the selector's observations

    def refresh(self) -> None:
        self.start = min(p[0] for p in self.pieces.values())
        ends = [p[1] for p in self.pieces.values()]
        self.end = None if any(e is None for e in ends) else max(ends)


class PerceptionFilter:
    """Merges, gates and holds detections for one `PolicySelector` session at a time.

    The responses still pending are kept apart (`_pending`, in the order of `responses`), so
    that time passing costs what is pending, not what the session has seen."""

    def __init__(self, model: PerceptionModel, tolerance: float = 0.05):
        self.model, self.tol = model, tolerance
        self.reset()

    def reset(self) -> None:
        self.responses: list[Response] = []
        self._pending: list[Response] = []     # those of `responses` still pending, in order
        self.spurious = 0
        self.merged = 0
        self.notes: list[str] = []        # what the filter did since the last decision
        self._auto = 0
        self.unsettled = False            # a response may be pending (cleared by `advance`)
        self.barrier = -math.inf          # the start of the latest robot action (`PolicySelector`)
        self.action_end: float | None = None    # ... and its end, once it ended
        self.action: str | None = None    # ... and its label
        self.closed = False               # the robot decided on the responses begun before it

    # --- reports ------------------------------------------------------------------------
    def report(self, label: str, start: float, end: float | None, confidence: float | None,
               ident: Any, valid: bool) -> tuple[str, Response | None]:
        """One detection report. Returns (what happened, the response it belongs to):
        ``new``, ``updated``, ``merged`` or ``duplicate``."""
        self.unsettled = True
        merge = self.model.merge(label)
        if ident is not None:
            for r in reversed(self.responses):
                piece = r.pieces.get(ident)
                if piece is not None and r.label == label:
                    return self._update(r, ident, piece, end, confidence)
        else:
            for r in reversed(self.responses):
                if r.label != label:
                    continue
                for key, piece in r.pieces.items():
                    if abs(piece[0] - start) <= self.tol:
                        return self._update(r, key, piece, end, confidence)
            self._auto += 1
            ident = ("auto", self._auto)
        for r in reversed(self.responses):
            if r.label == label and start >= r.start - self.tol and not self._across(r, start) \
                    and (r.end is None or start <= r.end + merge):
                r.pieces[ident] = [start, end]
                r.refresh()
                if confidence is not None:
                    r.confidence = max(confidence, r.confidence or 0.0)
                if r.placed is False:       # one piece begun in place puts the response there
                    r.placed = self._placed(label, start)
                if r.state == "dropped":
                    r.state = "pending"
                    self.spurious -= 1
                    self._pending = [p for p in self.responses if p.state == "pending"]
                self.merged += 1
                self._judge(r)
                return "merged", r
        r = Response(label, start, end, valid, confidence, self._onset(start),
                     self._placed(label, start),
                     self.action if start >= self.barrier else None, pieces={ident: [start, end]})
        self.responses.append(r)
        self._pending.append(r)
        if len(self.responses) > 64:
            old = self.responses.pop(0)
            if self._pending[0] is old:
                del self._pending[0]
        self._judge(r)
        return "new", r

    def _across(self, r: Response, start: float) -> bool:
        """Whether a piece begun at `start` answers the latest robot action (begun at
        `barrier`) rather than continues `r`: never across the action's start when `r` had
        ended before it; nor, once the robot decided on the responses begun before it (the
        node before it acts during responses and decides on them, `Node.decides`: `closed`),
        for any `r` begun before it, going on or not. A response decided on is answered: the
        person's next one, however soon after it or during it, answers the new action, as
        it does without the perception model (a dropout then splits a response in two, as it
        does for any response begun after the action)."""
        if not self.barrier + self.tol <= start + self.tol:
            return False
        if r.end is not None and r.end < self.barrier + self.tol:
            return True
        return self.closed and r.start < self.barrier - self.tol

    def _update(self, r: Response, key: Any, piece: list, end: float | None,
                confidence: float | None) -> tuple[str, Response]:
        if piece[1] is not None or end is None:
            return "duplicate", r
        piece[1] = max(end, piece[0])
        r.refresh()
        if confidence is not None:
            r.confidence = max(confidence, r.confidence or 0.0)
        self._judge(r)
        return "updated", r

    def doubted(self, r: Any) -> bool:
        """A `weak` response that perception doubted (a confidence below `DOUBTFUL`): it
        keeps the node listening for its whole window (`PolicySelector`). One weak only by
        `PerceptionModel.one_at_a_time` yields to a response that is not weak, but the node
        decides as soon as without it (a quick person's short answer is answered at once)."""
        conf = getattr(r, "confidence", None)
        return conf is not None and conf < DOUBTFUL and self.weak(r)

    def weak(self, r: Any) -> bool:
        """A finished response shorter than its label's lower quartile in training *that
        perception doubted* (a confidence below `DOUBTFUL`), or that answers a robot action
        answered one response at a time in training (`PerceptionModel.one_at_a_time`: of
        two responses to it at most one is real). Most spurious fragments that pass the
        gate are weak, so a weak trigger keeps the node listening for its whole window and
        yields to a response that is not weak (`PolicySelector`); a weak response alone
        still counts, later. Duration alone never makes a response weak: a quick person's
        genuine short answer, or a second response during another one (where training had
        such), is as short as a fragment."""
        if r.end is None:
            return False
        stats = self.model.get(r.label)
        if stats is None or not r.end - r.start < stats.doubt:
            return False
        conf = getattr(r, "confidence", None)
        if conf is not None and conf < DOUBTFUL:
            return True
        # an action answered one response at a time in training: of two, at most one is
        # real, and a short one yields to one that is not
        return self.model.one_at_a_time(getattr(r, "action", None))

    def _onset(self, start: float) -> bool | None:
        """Whether a detection begun at `start` began during the latest robot action (True),
        after it ended (False), or before it began (None: its own action is gone)."""
        if start < self.barrier - self.tol:
            return None
        return self.action_end is None or start < self.action_end

    def _placed(self, label: str, start: float) -> bool | None:
        """Whether a detection begun at `start` began where the responses of its label to
        the latest robot action began in training (`LabelPerception.in_place`)."""
        if start < self.barrier:
            return None
        return self.model.in_place(label, self.action, start - self.barrier,
                                   self.action_end is None or start < self.action_end)

    def _required(self, r: Response) -> float:
        stats = self.model.get(r.label)
        if stats is None:
            return 0.0
        if r.during is not None and any(stats.onset_floors):    # judged by its onset too
            need = stats.required(r.confidence, r.during)
        else:
            need = stats.required(r.confidence)
        return max(need, stats.out_of_place) if r.placed is False else need

    def _why(self, r: Response) -> str:
        """What a dropped detection fell short of, for `explain`."""
        stats = self.model.get(r.label)
        onset = "" if stats is None or r.during is None or not any(stats.onset_floors) else \
            (", begun during the robot action" if r.during else ", begun after the robot action")
        if r.placed is False:
            onset += f", begun {r.start - self.barrier:.2f} s into {self.action}, where no " \
                     f"response to it began in training"
        return f"{r.end - r.start:.2f} s < {self._required(r):.2f} s{onset}"

    def _judge(self, r: Response) -> None:
        if r.state == "pending" and r.end is not None and r.end - r.start >= self._required(r):
            r.state = "accepted"
            self._pending.remove(r)

    # --- time -----------------------------------------------------------------------------
    def advance(self, t: float) -> list[Response]:
        """Time is now t: accept open detections old enough, drop finished short ones whose
        merge window has passed. Returns the responses accepted now."""
        if not self.unsettled:        # nothing pending since the last look: nothing to do
            return []
        accepted = []
        left = []
        for r in self._pending:
            if r.end is None:
                if t >= r.start + self._required(r):
                    r.state = "accepted"
                    accepted.append(r)
                else:
                    left.append(r)
            else:
                if t < r.end + self.model.merge(r.label):
                    left.append(r)
                else:
                    r.state = "dropped"
                    self.spurious += 1
                    self.notes.append(f"dropped {r.label} {r.start:.2f}-{r.end:.2f} ({self._why(r)})")
        self._pending = left
        self.unsettled = bool(left)
        return accepted

    def finish(self) -> None:
        """The session ended: finished detections still waiting to be judged are spurious."""
        for r in self._pending:
            if r.end is not None:
                r.state = "dropped"
                self.spurious += 1
        self._pending = [r for r in self._pending if r.state == "pending"]

    def hold_until(self, deadline: float, matters: Callable[[Response], bool] | None = None
                   ) -> float | None:
        """How long a decision due at `deadline` waits for a detection too young to judge
        (at most its label's margin past the deadline); None when it need not wait."""
        if not self.unsettled:
            return None
        best = None
        for r in self._pending:
            if r.end is not None or r.start > deadline:
                continue
            ready = r.start + self._required(r)
            if ready <= deadline:
                continue        # accepted by the time the decision is due
            stats = self.model.get(r.label)
            until = min(ready, deadline + (stats.margin if stats else 0.0))
            if until > deadline and (matters is None or matters(r)):
                best = until if best is None else max(best, until)
        return best

    def ready(self, r: Response) -> float:
        """When the open detection `r` is accepted if it is still going on then (`advance`)."""
        return r.start + self._required(r)

    def pending(self) -> list[Response]:
        if not self.unsettled:
            return []
        return list(self._pending)

    def take_notes(self) -> list[str]:
        notes, self.notes = self.notes, []
        return notes


def filter_spans(model: PerceptionModel, spans: Iterable[Any], tolerance: float = 0.05) -> list:
    """Offline: the complete detections `spans` (label, start, end[, confidence]) as the
    filter keeps them (merged, short ones dropped), as (label, start, end) tuples by start."""
    f = PerceptionFilter(model, tolerance)
    for i, s in enumerate(sorted(spans, key=lambda s: (s[1], s[2], s[0]))):
        f.report(s[0], s[1], s[2], s[3] if len(s) > 3 else None, ("span", i), True)
    return sorted((r.label, r.start, r.end) for r in f.responses if r.state == "accepted")

