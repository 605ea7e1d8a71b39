"""The paper's validation experiment (section VI-A): play held-out demonstrations back.

Each recorded human response keeps its offset from the start of the robot action
it answered (the latest robot action started before the response began; the
k-th robot action of the replay stands for the k-th of the recording). A robot
action lasts as long as the recorded one at the same position when the labels
agree, else the model's mean duration. The session is event-driven: it jumps
from event to event (action ends, response onsets and offsets, the selector's
deadline), so it is exact and fast.

Decision accuracy: `ReplayResult.decisions_correct` is closed-loop (`closed_loop_correct`: the
replayed decisions that agree with the recording at the same position, until the sequences
part); `teacher_forced_correct` is `decision_accuracy` (each recorded decision taken with the
recorded past).
"""
from __future__ import annotations

import heapq
import math
from bisect import bisect_right
from dataclasses import asdict, dataclass, field
from typing import Iterable, Sequence

from .context import END, Span, context, step_token
from .demonstrations import Demonstration
from .model import TCGModel, listens_for
from .observation import Observation
from .policy import PolicySelector, predict


@dataclass
class ReplayResult:
    name: str
    recorded: list[str]
    produced: list[str]
    match: bool
    outcome: str
    reason: str = ""
    decisions: int = 0
    # closed loop: the replayed session's decisions, as its selector took them (perception
    # filter and all), that agree with the recording at the same position, until they part
    decisions_correct: int = 0
    orders: list[int] = field(default_factory=list)
    # teacher-forced: each recorded decision taken with the recorded past (`decision_log`)
    teacher_forced_correct: int = 0

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class ReplayReport:
    results: list[ReplayResult]

    @property
    def reproduced(self) -> int:
        return sum(r.match for r in self.results)

    @property
    def decisions(self) -> int:
        return sum(r.decisions for r in self.results)

    @property
    def decisions_correct(self) -> int:
        """Closed loop (`closed_loop_correct`): the decisions the replays took as recorded."""
        return sum(r.decisions_correct for r in self.results)

    @property
    def teacher_forced_correct(self) -> int:
        """Teacher-forced (`decision_accuracy`): each recorded decision given the recorded past."""
        return sum(r.teacher_forced_correct for r in self.results)

    def to_dict(self) -> dict:
        n = len(self.results)
        return {"demos": n, "reproduced": self.reproduced,
                "rate": self.reproduced / n if n else 0.0,
                "decisions": self.decisions, "decisions_correct": self.decisions_correct,
                "teacher_forced_correct": self.teacher_forced_correct,
                "results": [r.to_dict() for r in self.results]}


def anchored_responses(demo: Demonstration, tol: float) -> dict[int, list[tuple[str, float, float]]]:
    """k -> (label, start offset, end offset) of the responses to the k-th robot action
    (the latest one started before the response began)."""
    robot = demo.robot_actions
    starts = [a.start for a in robot]
    ordered = all(x <= y for x, y in zip(starts, starts[1:]))    # as recorded: one search each
    out: dict[int, list[tuple[str, float, float]]] = {}
    for o in demo.transitions:
        if ordered:
            k = max(0, bisect_right(starts, o.start + tol) - 1)
        else:
            k = 0
            for i, a in enumerate(robot):
                if a.start <= o.start + tol:
                    k = i
        out.setdefault(k, []).append((o.label, o.start - robot[k].start, o.end - robot[k].start))
    return out


def replay_duration(model: TCGModel, demo: Demonstration, k: int, label: str,
                    robot: Sequence | None = None) -> float:
    """How long the k-th replayed action lasts: as recorded when the labels agree, else the
    model's mean duration. `robot`: `demo.robot_actions`, when the caller has it (a replay
    asks once per action: without it, a replay would be quadratic in the recording)."""
    if robot is None:
        robot = demo.robot_actions
    if 0 <= k < len(robot) and robot[k].label == label:
        return robot[k].duration
    return model.nodes[label].duration


def decision_log(model: TCGModel, demo: Demonstration, observations: Sequence[Span] | None = None
                 ) -> list[tuple[str, str | None]]:
    """Teacher forcing: (recorded next action, predicted one) at each recorded decision.

    The observations can be replaced (the noisy ones of the experiments); the
    prediction is None when nothing could be inferred.
    """
    tol = model.tolerance
    robot = [Span(a.label, a.start, a.end) for a in demo.robot_actions]
    obs = list(observations) if observations is not None else \
        [Span(a.label, a.start, a.end) for a in demo.transitions]
    occurrence: dict[int, int] = {}
    previous = "START"
    out: list[tuple[str, str | None]] = []
    for i, a in enumerate(robot):
        target = robot[i + 1].label if i + 1 < len(robot) else END
        node = model.nodes.get(a.label)
        if node is None:   # an action the model never saw: no decision from here on is right
            out += [(b.label, None) for b in robot[i + 1:]] + [(END, None)]
            break
        occurrence[node.group] = occurrence.get(node.group, 0) + 1
        before = robot[i + 1].start - tol if i + 1 < len(robot) else math.inf
        triggers = listens_for(model).get(a.label, frozenset())
        ctx = context(a, occurrence[node.group], previous, obs, before, tol, model.relations,
                      valid=triggers.__contains__)
        d = predict(model, ctx)
        out.append((target, None if d is None else d.label))
        previous = step_token(a.label, ctx["T"])
    return out


def decision_accuracy(model: TCGModel, demo: Demonstration) -> tuple[int, int]:
    """(decisions, correct ones) of `decision_log`."""
    log = decision_log(model, demo)
    return len(log), sum(target == predicted for target, predicted in log)


def closed_loop_correct(recorded: Sequence[str], produced: Sequence[str], outcome: str) -> int:
    """The decisions of a replayed session that agree with the recording's at the same
    position, counted until the sequences part: the decision after the k-th action is the
    (k+1)-th action, or the session's end (right only when it ended by success, as every
    recording did). A session that is not reproduced never has all its decisions right."""
    rec = list(recorded) + [END]
    prod = list(produced) + ([END] if outcome == "success" else [])
    same = 0
    for a, b in zip(rec, prod):
        if a != b:
            break
        same += 1
    return max(0, same - 1)     # the first action is the start, not a decision


def mismatch_reason(recorded: Sequence[str], produced: Sequence[str], outcome: str) -> str:
    """Why a replayed session does not count: where the sequences part, or how it ended."""
    if list(produced) != list(recorded):
        k = next((i for i, (a, b) in enumerate(zip(produced, recorded)) if a != b),
                 min(len(produced), len(recorded)))
        return (f"differs at action {k}: recorded {recorded[k] if k < len(recorded) else 'END'}, "
                f"produced {produced[k] if k < len(produced) else 'END'}")
    return f"session ended by {outcome}" if outcome != "success" else ""


def max_replayed(recorded: int) -> int:
    """The most actions a replay of a recording of `recorded` robot actions begins at one
    simulated instant before it is cut (zero-length actions and waits). A session's actions
    are bounded in any case by the selector (`PolicySelector.max_actions`, from the model's
    longest demonstration: at most 2 x `tcg_bt.model.schema.MAX_ACTIONS` + 2)."""
    return 2 * recorded + 2


def replay_one(model: TCGModel, demo: Demonstration, selector: PolicySelector | None = None,
               perception=None, horizon: float | None = None) -> ReplayResult:
    """Replay one demonstration closed-loop through a `PolicySelector`.

    `perception`, if given, maps the list of observations of each robot action
    to what perception reports (the noise stage of the experiments): (label, start,
    end) tuples, each optionally with a dict {"confidence": c, "complete": bool}.
    """
    sel = selector or PolicySelector(model)
    session = _Replay(model, demo, sel, perception)
    recorded = [a.label for a in session.robot]
    t0 = session.robot[0].start
    horizon = t0 + (horizon if horizon is not None else 2 * max(demo.end - demo.start, 1.0))
    reason = session.run(t0, horizon, max_replayed(len(recorded)))
    produced = session.produced
    outcome = sel.outcome or "cut"
    match = produced == recorded and outcome == "success"
    if not reason:
        reason = mismatch_reason(recorded, produced, outcome)
    n, forced = decision_accuracy(model, demo)
    orders = [d.order for d in sel.decisions[1:]]
    return ReplayResult(demo.name, recorded, produced, match, outcome, "" if match else reason,
                        n, closed_loop_correct(recorded, produced, outcome), orders, forced)


class _Replay:
    """One event-driven replay: a queue of (time, order, kind, payload) events (action ends,
    response onsets and offsets) that the selector's deadlines interleave with."""

    def __init__(self, model: TCGModel, demo: Demonstration, sel: PolicySelector,
                 perception) -> None:
        self.model, self.demo, self.sel, self.perception = model, demo, sel, perception
        self.robot = demo.robot_actions
        self.anchored = anchored_responses(demo, model.tolerance)
        self.events: list[tuple[float, int, str, object]] = []
        self.pushed = 0
        self.produced: list[str] = []

    def push(self, t: float, kind: str, payload: object) -> None:
        heapq.heappush(self.events, (t, self.pushed, kind, payload))
        self.pushed += 1

    def begin(self, label: str, t: float) -> None:
        """The k-th action begins at t: its end and the recorded responses to the k-th
        recorded action (through `perception`, if given) are queued."""
        k = len(self.produced)
        self.produced.append(label)
        self.sel.action_started(label, t)
        duration = replay_duration(self.model, self.demo, k, label, self.robot)
        self.push(t + duration, "end", label)
        responses = [(lab, t + s, t + e) for lab, s, e in self.anchored.get(k, ())]
        if self.perception is not None:
            responses = self.perception(responses, (label, t, t + duration))
        for i, (lab, s, e, *info) in enumerate(responses):
            # each response has an identity; perception may add {"confidence": c,
            # "complete": True} (reported once, at its end, as a speech recogniser does)
            info = info[0] if info else {}
            s, conf, ident = max(s, t), info.get("confidence"), (k, i)
            if not info.get("complete"):
                self.push(s, "onset", (lab, s, None, conf, ident))
            self.push(max(e, s), "offset", (lab, s, max(e, s), conf, ident))

    def run(self, t0: float, horizon: float, limit: int) -> str:
        """Jump from event to event (or deadline) until the session ends; why it was cut or
        stalled, or "". Actions and waits of zero length let no simulated time pass, so the
        horizon would not end such a session: at most `limit` actions begin at one instant."""
        sel, events = self.sel, self.events
        self.begin(sel.start(t0).action, t0)
        t = t0
        instant, at_instant = t0, 1
        while not sel.ended:
            deadline = sel.deadline
            nxt = events[0][0] if events else math.inf
            if deadline is not None and deadline <= nxt:
                t = max(t, deadline)
                if t > horizon:
                    return "cut: ran past twice the recording's length"
                d = sel.step(t)
                if d is not None and d.action is not None:
                    instant, at_instant = (instant, at_instant + 1) if t == instant else (t, 1)
                    if at_instant > limit:
                        return (f"cut: more than {limit} actions at one instant (twice the "
                                f"recording's, and 2)")
                    self.begin(d.action, t)
                continue
            if not events:
                return "stalled: nothing left to happen"
            t, _, kind, payload = heapq.heappop(events)
            if t > horizon:
                return "cut: ran past twice the recording's length"
            if kind == "end":
                sel.action_ended(payload, t)
            else:   # an onset (end None) or an offset
                sel.observe(Observation(*payload))
        return ""


def replay(model: TCGModel, demos: Iterable[Demonstration], **kwargs) -> ReplayReport:
    return ReplayReport([replay_one(model, d, **kwargs) for d in demos])
