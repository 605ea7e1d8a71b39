"""Algorithm 2: policy selection with a learned TCG, on time it is given.

`PolicySelector` has no clock of its own: every call carries the current time.
The executive tells it when each robot action really started and ended, and
perception feeds it observations; `step(t)` returns the next `Decision` when
its deadline has passed. Nothing here raises on bad observations: they are
discarded and counted.

Observations take one path (`observe`): the perception filter (`tcg_bt.perception`), or
without a perception model `_Direct`, keeps them and says which responses count. A decision
costs the same whatever the session's length: the responses are kept by start as well
(`context.Observed`), and the next decision's context is kept up to date as actions and
responses arrive, with the decision rule of `tcg_bt.context`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..context import (FEATURES, TIMEOUT, Observed, Span, context, step_token,
                       trigger_and_relation)
from ..model import TCGModel, listens_for, never_timed_out
from ..perception import PerceptionFilter
from .predict import Decision, predict, predict_key

HISTORY = 64   # observations kept: contexts only need the latest few
_NOTHING: frozenset[str] = frozenset()
# the occurrence index K as text, each made once (longer sessions add theirs; a session's
# occurrences are bounded by its max_actions)
_ORDINALS: dict[int, str] = {k: str(k) for k in range(HISTORY)}


@dataclass
class _Obs:
    """An observation kept without a perception model."""

    label: str
    start: float
    end: float | None
    valid: bool
    ident: Any = None      # Observation.id: an offset closes only the onset of the same id
    state: str = "accepted"     # as a `Response` of the perception filter: counted at once
    listed: bool = False


class _Direct:
    """What keeps the observations without a perception model (as `PerceptionFilter.report`
    does with one): each is a response at once; an offset closes the onset of the same
    identity (without one: of the same label begun within the tolerance)."""

    def __init__(self, tolerance: float):
        self.tol = tolerance
        self.responses: list[_Obs] = []

    def report(self, label: str, start: float, end: float | None, confidence: float | None,
               ident: Any, valid: bool) -> tuple[str, _Obs]:
        for o in reversed(self.responses):
            if o.label == label and (o.ident == ident if ident is not None
                                     else abs(o.start - start) <= self.tol):
                if o.end is None and end is not None:
                    o.end = max(end, o.start)
                    return "updated", o
                return "duplicate", o
        o = _Obs(label, start, end, valid, ident)
        self.responses.append(o)
        if len(self.responses) > HISTORY:
            del self.responses[0]
        return "new", o


MAX_OPTION_SECONDS = 1e12      # tolerance and max_wait: as a demonstration's times (limits.MAX_SECONDS)


def _check_option(name: str, value: Any, hi: float) -> None:
    """An option of `PolicySelector` (None: the model's) is a number in [0, hi]: NaN, a
    negative or a string (an XML attribute the parser could not convert, `min_confidence=
    "high"`) would make every comparison of a tick quietly false or discard every response."""
    if value is None and name != "min_confidence":
        return
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not 0 <= value <= hi:
        raise ValueError(f"{name} must be a number from 0 to {hi:g}, got {value!r}")


class PolicySelector:
    """Runs one session at a time over a model; see the module docstring.

    fallback: "auto" (the model's fallback, by default its ABORT node, else end
    the session as failed), an action label, or None (end as failed).
    perception: use the model's perception model (`tcg_bt.perception`: merge pieces,
    gate short detections, hold a decision for a young one) when it has one.
    """

    def __init__(self, model: TCGModel, fallback: str | None = "auto",
                 max_wait: float | None = None, min_confidence: float = 0.0,
                 tolerance: float | None = None, perception: bool = True):
        if not isinstance(model, TCGModel):
            raise TypeError(f"PolicySelector: model must be a TCGModel, got {type(model).__name__}"
                            + ("; load it first: tcg_bt.load_model(path)" if isinstance(model, str) else ""))
        self.model = model
        _check_option("tolerance", tolerance, MAX_OPTION_SECONDS)
        _check_option("max_wait", max_wait, MAX_OPTION_SECONDS)
        _check_option("min_confidence", min_confidence, 1.0)
        if not isinstance(perception, bool):
            raise ValueError(f"perception must be true or false, got {perception!r}")
        self.tol = model.tolerance if tolerance is None else tolerance
        self.fallback = model.fallback if fallback == "auto" else fallback
        if self.fallback is not None and self.fallback not in model.nodes:
            raise ValueError(f"fallback {self.fallback!r} is not an action of the model "
                             f"(actions: {', '.join(model.actions)})")
        self.max_wait = model.max_wait if max_wait is None else max_wait
        self.min_confidence = min_confidence
        self.use_perception = perception
        self.perception = PerceptionFilter(model.perception, self.tol) \
            if perception and getattr(model, "perception", None) is not None else None
        self._weak = self.perception.weak if self.perception is not None else None
        longest = int(model.summary.get("longest", 25))
        self.max_actions = 2 * longest + 2
        self._labels: dict[str, tuple] = {}     # label -> (its valid triggers, never timed out)
        self.reset()

    # --- session -------------------------------------------------------------------------
    def reset(self) -> None:
        self.actions: list[list[Any]] = []      # [label, start, end|None]
        self.observations: list[Any] = []      # the responses decisions see, as they came
        self._observed = Observed()             # the same, by start
        self.decisions: list[Decision] = []
        self.occurrence: dict[int, int] = {}
        self.previous = "START"
        self.outcome: str | None = None         # "success" | "fallback" | "failed"
        self.fallback_used = False
        self.counts = {"observations": 0, "discarded": 0, "unknown": 0, "invalid": 0,
                       "malformed": 0, "low_confidence": 0, "duplicates": 0, "late_reports": 0,
                       "spurious": 0}
        if self.perception is not None:
            self.perception.reset()
        self._keeper = self.perception if self.perception is not None else _Direct(self.tol)
        self._held: tuple[float, float] | None = None   # (deadline, held until) of a hold
        self._hold_base: float | None = None            # the deadline a hold began from
        self._deadline_cache: float | None = None
        self._key: tuple | None = None    # the next decision's context, kept up to date
        self._note: str | None = None     # ... and what weak responses did to it
        self._horizon = -math.inf         # ... for a decision when all kept began before this
        self._weak_seen = False      # a weak response has been listed (perception): decide
        #                              with `weighed_trigger_of` (the same answer without one)
        self._dirty = True
        self.started = False

    @property
    def ended(self) -> bool:
        return self.outcome is not None

    @property
    def current(self) -> str | None:
        return self.actions[-1][0] if self.actions else None

    @property
    def last_decision(self) -> Decision | None:
        return self.decisions[-1] if self.decisions else None

    def start(self, t: float) -> Decision:
        """Begin a session at the model's start node."""
        self.reset()
        self.started = True
        label = self.model.start_node
        node = self.model.nodes[label]
        total = sum(n.start for n in self.model.nodes.values()) or 1
        d = Decision(time=t, origin=None, action=label, probability=node.start / total,
                     candidates={n.label: n.start / total for n in self.model.nodes.values() if n.start},
                     reason="start node")
        self._begin(label, t)
        self.decisions.append(d)
        return d

    def _begin(self, label: str, t: float) -> None:
        g = self.model.nodes[label].group
        k = self.occurrence[g] = self.occurrence.get(g, 0) + 1
        if len(self.actions) >= HISTORY:    # dropped first: the list never grows past HISTORY
            del self.actions[0]
        self.actions.append([label, t, None])
        if self.perception is not None:
            p = self.perception
            p.barrier, p.action_end, p.action = t, None, label
            # the node before it decided on its responses (`_judged`): they are answered
            p.closed = len(self.actions) > 1 \
                and bool(self.model.nodes[self.actions[-2][0]].decides)
        # what the decision after this action needs of it, made once
        known = self._labels.get(label)
        if known is None:
            known = self._labels[label] = (
                listens_for(self.model).get(label, _NOTHING).__contains__,
                label in never_timed_out(self.model))
        self._valid, self._silent = known
        self._k = _ORDINALS.get(k) or _ORDINALS.setdefault(k, str(k))
        self._key = self._note = None
        self._dirty = True

    # --- what the executive reports --------------------------------------------------------
    def action_started(self, label: str, t: float) -> None:
        """The current action really started at t (default: when it was selected)."""
        if self.actions and self.actions[-1][0] == label and self.actions[-1][2] is None \
                and _finite(t):
            self.actions[-1][1] = t
            if self.perception is not None:
                self.perception.barrier = t
            self._dirty = True
            self._key = self._note = None
        else:
            self.counts["late_reports"] += 1

    def action_ended(self, label: str, t: float) -> None:
        """The current action really ended at t; the deadline runs from here."""
        if self.actions and self.actions[-1][0] == label and self.actions[-1][2] is None \
                and _finite(t):
            self.actions[-1][2] = max(t, self.actions[-1][1])
            if self.perception is not None:
                self.perception.action_end = self.actions[-1][2]
            self._dirty = True
            self._refresh_key()
        else:
            self.counts["late_reports"] += 1

    # --- what perception reports -----------------------------------------------------------
    def observe(self, obs: Any) -> bool:
        """Take one observation; returns False when it was discarded (and counts why)."""
        self.counts["observations"] += 1
        try:
            label, start, end = obs.label, obs.start, obs.end
            conf = getattr(obs, "confidence", None)
            start = float(start)
            end = None if end is None else float(end)
            if not isinstance(label, str) or not math.isfinite(start) \
                    or (end is not None and (math.isnan(end) or end < start - self.tol)):
                raise ValueError
        except (AttributeError, TypeError, ValueError, OverflowError):
            return self._discard("malformed")
        if conf is not None:
            try:
                if not float(conf) >= self.min_confidence:
                    return self._discard("low_confidence")
            except (TypeError, ValueError, OverflowError):
                return self._discard("malformed")
        if label not in self.model.transitions:
            return self._discard("unknown")
        if end is not None and math.isinf(end):
            end = None
        ident = getattr(obs, "id", None)
        current = self.current
        valid = current is not None and label in listens_for(self.model).get(current, ())
        what, r = self._keeper.report(label, start, end, None if conf is None else float(conf),
                                      ident, valid)
        if what == "duplicate":
            self.counts["duplicates"] += 1
            return False
        if what == "new" and not valid:
            self.counts["invalid"] += 1
            self.counts["discarded"] += 1
        if r.listed:
            self._observed.moved(r)     # a merge may have moved its start
            if self._weak is not None and not self._weak_seen and self._weak(r):
                self._weak_seen = True
            self._refresh_key()
        elif r.state == "accepted":
            self._list(r)
            self._refresh_key()
        self._perceived()
        return r.valid

    def _list(self, r: Any) -> None:
        """The response `r` counts from now on (the perception filter accepted it)."""
        r.listed = True
        if len(self.observations) >= HISTORY:
            self._observed.remove(self.observations.pop(0))
        self.observations.append(r)
        self._observed.add(r)
        if self._weak is not None and not self._weak_seen and self._weak(r):
            self._weak_seen = True

    def _perceived(self) -> None:
        if self.perception is not None:
            self.counts["spurious"] = self.perception.spurious
        self._dirty = True

    def _matters(self, r: Any) -> bool:
        """Whether the decision due now would differ if the young detection `r` counted."""
        label, start, end = self.actions[-1]
        node = Span(label, start, end)
        g = self.model.nodes[label].group
        valid = listens_for(self.model).get(label, frozenset()).__contains__
        spans = [Span(o.label, o.start, math.inf if o.end is None else o.end)
                 for o in self._observed.since(start - self.tol)]
        found = []
        for extra in ([], [Span(r.label, r.start)]):
            ctx = context(node, self.occurrence.get(g, 1), self.previous, spans + extra,
                          math.inf, self.tol, self.model.relations, valid=valid)
            d = predict(self.model, ctx)
            found.append(None if d is None else d.label)
        return found[0] != found[1] or found[0] is None

    def _discard(self, why: str) -> bool:
        self.counts[why] += 1
        self.counts["discarded"] += 1
        return False

    # --- deciding --------------------------------------------------------------------------
    def _trigger_and_latest(self, before: float) -> tuple[Any, Any]:
        """(trigger, latest response) of the decision after the current action, from the
        responses begun before `before` (`context.Observed.trigger_and_latest`): the latest
        valid one begun since the action began; with weak responses among them
        (`PerceptionFilter.weak`), the latest that is not (`context.weighed_trigger_of`)."""
        return self._observed.trigger_and_latest(self.actions[-1][1] - self.tol, before, self._valid,
                                                 self._weak if self._weak_seen else None)

    @property
    def deadline(self) -> float | None:
        """When `step` will next decide, given what is known now; None while an action runs."""
        if self.outcome is not None or not self.actions or self.actions[-1][2] is None:
            return None
        if not self._dirty:
            return self._deadline_cache
        label, _start, end = self.actions[-1]
        node = self.model.nodes[label]
        deadline = end + (self.max_wait if self._never_timed_out(label) else node.timeout)
        if node.waits:
            deadline = self._waited(label, end, node, deadline)
        elif node.decides:
            deadline = self._judged(end, node, deadline)
        self._held = None
        if self.perception is not None:    # a detection too young to judge: wait a little
            hold = self.perception.hold_until(deadline, self._matters)
            if hold is not None and hold > deadline:
                self._held, deadline = (deadline, hold), hold
                if self._hold_base is None:
                    self._hold_base = self._held[0]
        self._deadline_cache = deadline
        self._dirty = False
        return deadline

    def _waited(self, label: str, end: float, node: Any, window: float) -> float:
        """The deadline of a node that waits for responses: after the latest of its own
        triggers begun before the deadline has ended, plus the wait learned for it; never
        while any of them is still going on (but not for ever: `max_wait`), and again for
        a response that began before the deadline so found (one begun after the listening
        window while another was still going on is heard, not cut off)."""
        own = self.model.triggers.get(label, ())
        deadline = window
        lo = self.actions[-1][1] - self.tol
        for _ in range(HISTORY):
            # one of its own responses begun before the deadline and still going on: wait
            going = [o.start for o in self._observed.between(lo, deadline)
                     if o.end is None and o.label in own]
            if going:
                return max(end, min(going)) + node.timeout + self.max_wait
            trig = self._trigger_and_latest(deadline)[0]
            # a response heard only through the node's role group (`listens_for`) triggers,
            # but the node waits only for the responses it was seen waiting for
            if trig is None or trig.label not in own:
                return deadline
            cap = max(end, trig.start) + node.timeout + self.max_wait
            if trig.end is None:
                return cap
            wait = self.model.trigger_wait.get((label, trig.label), node.timeout)
            # a weak response keeps the node listening for its whole window
            floor = window if self._weak_seen and self.perception.doubted(trig) else end
            new = min(cap, max(floor, trig.end + wait))
            if self._trigger_and_latest(new)[0] is trig or new <= deadline:
                return new
            deadline = new
        return deadline

    def _judged(self, end: float, node: Any, window: float) -> float:
        """The deadline of a node that acts during responses and was seen deciding on them
        (`Node.decides`): the learned wait after the onset of a response it listens for,
        begun in the listening window (or after the action's end, when later), with the
        response as it stands then (still going on, as the recording's next action
        overlapped it); the earliest such; without one, the window. A doubted weak
        response does not count. Never sooner than the tolerance after the action's end (a
        response still going on then ends later than the action by more than the tolerance,
        so its relation is the one learning read from the recording, `recorded_steps`, with
        its real end) nor after the response's onset (the decision hears it: begun more
        than the tolerance before)."""
        found = math.inf
        tol = self.tol
        lo = self.actions[-1][1] - tol
        doubted = self.perception.doubted if self._weak_seen else None
        for o in self._observed.between(lo, window):
            wait = node.decides.get(o.label)
            if wait is None or not self._valid(o.label) or (doubted is not None and doubted(o)):
                continue
            found = min(found, max(max(end, o.start) + wait, o.start + 2 * tol, end + tol))
        if self.perception is not None:
            # an open detection the filter will accept if it goes on: decide then, at the
            # earliest (`step` accepts it first; dropped, the deadline is found again)
            p = self.perception
            for r in p.pending():
                wait = node.decides.get(r.label)
                if wait is None or r.end is not None or not lo <= r.start < window \
                        or not self._valid(r.label):
                    continue
                found = min(found, max(max(end, r.start) + wait, r.start + 2 * tol, end + tol,
                                       p.ready(r)))
        return window if found == math.inf else found

    def step(self, t: float) -> Decision | None:
        """Decide if the deadline has passed: returns the decision, else None."""
        finite = t - t == 0.0 if type(t) is float else _finite(t)    # _finite, for a float
        p = self.perception
        # nothing pending (`unsettled` False): time passing changes nothing
        if p is not None and p.unsettled and self.outcome is None and finite:
            accepted = p.advance(t)
            if accepted or p.spurious != self.counts["spurious"]:
                for r in accepted:
                    self._list(r)
                if accepted:
                    self._refresh_key()
                self._perceived()
        deadline = self.deadline
        if deadline is None or not finite or t < deadline:
            return None
        held, self._hold_base = self._hold_base, None
        weak = None
        if self._weak_seen:
            before = t - self.tol
            weak = self._note if self._key is not None and self._horizon < before \
                else self._weak_note(before)
        d = self._decide(t)
        if p is not None and (weak or p.notes or p.unsettled or self.outcome is not None
                              or held is not None):
            self._explain_perception(d, held, weak)
        return d

    def _weak_note(self, before: float) -> str | None:
        """What the weak responses of the current node did to the decision after it, from the
        responses begun before `before`."""
        start = self.actions[-1][1]
        trig, _ = self._trigger_and_latest(before)
        weak = self._weak
        mine = [o for o in self._observed.between(start - self.tol, before)
                if weak(o) and o is not trig]
        notes = [f"set aside weak {o.label} {o.start:.2f}-{o.end:.2f}" for o in mine]
        if trig is not None and weak(trig):
            # only a doubted one keeps the node listening (`_waited`); one weak by one
            # response at a time alone counts as soon as without the perception model
            how = "listened to the end of the window" if self.perception.doubted(trig) \
                else "counted, no other response to weigh it against"
            notes.append(f"weak {trig.label} {trig.start:.2f}-{trig.end:.2f}: {how}")
        return "; ".join(notes) or None

    def _explain_perception(self, d: Decision, held: float | None, weak: str | None = None
                            ) -> None:
        """Add what the perception filter did before this decision to its reason."""
        if self.ended:
            self.perception.finish()
            self._perceived()
        notes = self.perception.take_notes()
        if weak:
            notes.append(weak)
        if held is not None and d.time > held:
            self.counts["held"] = self.counts.get("held", 0) + 1
            notes.append(f"held {d.time - held:.2f} s for a detection too young to judge")
        young = [r for r in self.perception.pending() if r.end is None and r.start <= d.time]
        if young:
            notes.append("ignored " + ", ".join(f"{r.label} from {r.start:.2f} (too young)"
                                                for r in young))
        if notes:
            d.reason = (d.reason + "; " if d.reason else "") + "perception: " + "; ".join(notes)

    def _context_key(self, before: float) -> tuple[str, str, str, str, str]:
        """The context of the decision after the current action, from the responses begun
        before `before` (`context.context`, the responses as `_trigger_and_latest` weighs
        them): its values in the order of FEATURES, the key of the model's remembered
        predictions (`predict_key`)."""
        label, start, end = self.actions[-1]
        trig, last = self._trigger_and_latest(before)
        T, R = trigger_and_relation(Span(label, start, end), trig, last, self.tol,
                                    self.model.relations)
        return label, T, R, self._k, self.previous

    def _refresh_key(self) -> None:
        """The context key of the next decision and its weak responses' note, as actions and
        responses arrive: right for a decision at any time after every response kept has
        begun (`step`, `_decide`)."""
        if self.actions and self.actions[-1][2] is not None:
            self._key = self._context_key(math.inf)
            self._note = self._weak_note(math.inf) if self._weak_seen else None
            self._horizon = self._observed.latest_start
        else:
            self._key = self._note = None

    def _never_timed_out(self, label: str) -> bool:
        """A node that goes on to other actions but never timed out in training has no
        learned reason to stop listening: it listens up to `max_wait`, then falls back
        (`tcg_bt.model.never_timed_out`)."""
        return label in never_timed_out(self.model)

    def _decide(self, t: float) -> Decision:
        label = self.actions[-1][0]
        before = t - self.tol
        key = self._key
        if key is None or not self._horizon < before:
            key = self._context_key(before)
        d = predict_key(self.model, key)
        silent = key[1] == TIMEOUT and self._silent
        if silent:      # never through another node's TIMEOUT edge
            d = None
        cut = d is not None and d.action is not None and len(self.decisions) >= self.max_actions
        if d is None or cut:
            ctx = dict(zip(FEATURES, key))
        if d is None:
            if self.fallback is not None and not self.fallback_used:
                why = (f"{label} never timed out in training: listened {self.max_wait:g} s, "
                       if silent else "no action can be inferred from this context: ")
                d = Decision(time=t, origin=label, action=self.fallback, probability=0.0,
                             context=ctx, fallback=True, order=0,
                             reason=f"{why}fallback {self.fallback}")
                self.fallback_used = True
            else:
                why = (f"{label} never timed out in training: listened {self.max_wait:g} s"
                       if silent else "no action can be inferred")
                d = Decision(time=t, origin=label, action=None, probability=0.0, context=ctx,
                             fallback=True, order=0, reason=f"{why}: session failed")
                self.outcome = "failed"
        elif cut:
            d = Decision(time=t, origin=label, action=None, probability=0.0, context=ctx,
                         fallback=True, order=0,
                         reason=f"more than {self.max_actions} actions: session cut")
            self.outcome = "failed"
        d.time = t
        self.decisions.append(d)
        self.previous = step_token(label, key[1])
        if d.action is None:
            if self.outcome is None:
                self.outcome = "fallback" if self.fallback_used else "success"
        else:
            self._begin(d.action, t)
        self._dirty = True
        return d

    # --- status ----------------------------------------------------------------------------
    def context_line(self, n: int = 4) -> str:
        """The temporal context as one line: the last robot steps and their triggers."""
        parts = []
        for d in self.decisions[-n:]:
            trig = d.context.get("T")
            rel = d.context.get("R")
            if d.origin is not None:
                parts.append(f"·{trig}{'(' + rel + ')' if rel and rel != 'none' else ''}·")
            parts.append(d.label)
        return " ".join(parts)

    def status(self) -> dict[str, Any]:
        return {"node": self.current, "deadline": self.deadline, "outcome": self.outcome,
                "decisions": len(self.decisions), **self.counts}


def _finite(t: Any) -> bool:
    try:
        return math.isfinite(float(t))
    except (TypeError, ValueError):
        return False
