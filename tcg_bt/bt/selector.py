"""`TCGSelector`: a py_trees composite whose children are action subtrees gated by a learned TCG.

The TCG (through `tcg_bt.PolicySelector`) picks the next robot action; the
selector ticks only that action's subtree, tells the policy when the subtree
really started and ended (the tick times), and feeds it the observations that
perception posts on the blackboard. `TCGGuard` does the same for trees whose
structure the user wants to keep: the selector then has no children and the
guards, anywhere in the tree, run their child only while their action is selected.

Blackboard protocol (keys configurable):

* ``/tcg/observations``: a list producers append `tcg_bt.Observation` to (dicts
  ``{"label", "start", "end"}`` and ``(label, start[, end])`` tuples are accepted
  too). The selector consumes the list every tick (it empties it in place).
  Anything that is not an observation is counted, never raised.
* ``/tcg/action``: the running robot action as an `ActionInfo` (label, start,
  expected end, end, index in the session), or None between sessions; the
  simulated humans and perception watch it.

When an action subtree FAILS: with ``on_failure="fail"`` (default) the session
ends at once and the selector returns FAILURE (``outcome == "action_failed"``);
with ``on_failure="continue"`` the failure counts as the action's end and the
TCG decides what comes next, as if it had succeeded.

No annotations import from ``__future__`` here: py_trees' XML parser converts
attribute strings using the constructors' runtime type hints.
"""
import dataclasses
import itertools
from dataclasses import dataclass
from typing import Any

import py_trees
from py_trees.common import Access, Status
from py_trees.ports import PortsMixin

from ..model import TCGModel
from ..observation import Observation
from ..policy import Decision, PolicySelector

_SESSIONS = itertools.count(1)
OBSERVATIONS = "/tcg/observations"
ACTION = "/tcg/action"
ON_FAILURE = ("fail", "continue")


@dataclass(frozen=True)
class ActionInfo:
    """The selected robot action as published on the blackboard (times on the tree's clock)."""

    label: str
    start: float
    expected_end: float
    end: float | None = None
    index: int = 0        # k-th robot action of the session
    session: int = 0


@dataclass
class ActionRecord:
    """One robot action of a session, for reports: what ran, when, and why it was chosen."""

    label: str
    start: float
    end: float | None
    probability: float
    status: str = "running"   # running | success | failure | stopped

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def action_label(child: py_trees.behaviour.Behaviour) -> str:
    """The action a child subtree stands for: its `tcg_action`, else the last part of its name."""
    label = getattr(child, "tcg_action", None)
    return label if isinstance(label, str) and label else child.name.rsplit(".", 1)[-1]


class TCGSelector(PortsMixin, py_trees.composites.Selector):
    """Lets the TCG choose which action subtree runs; RUNNING until the session ends.

    `actions` maps every model action to a behaviour; None means the actions
    are run by `TCGGuard`s elsewhere in the tree. Returns SUCCESS when the
    session ended normally, FAILURE when it failed (fallback used, nothing
    could be inferred, or an action subtree failed; see the module docstring).
    """

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str = "TCG", model: TCGModel | None = None,
                 actions: dict | None = None, clock: Any = None, fallback: str | None = "auto",
                 max_wait: float | None = None, min_confidence: float = 0.0,
                 on_failure: str = "fail", tolerance: float | None = None,
                 perception: bool = True, observations_key: str = OBSERVATIONS,
                 action_key: str = ACTION, children: list | None = None,
                 behaviour_class_name: str | None = None):
        if model is None or clock is None:
            raise ValueError(f"TCGSelector {name!r} needs a model and a clock")
        if on_failure not in ON_FAILURE:
            raise ValueError(f"on_failure must be one of {ON_FAILURE}, got {on_failure!r}")
        if actions is None and children:
            actions = {}
            for child in children:
                label = action_label(child)
                if label in actions:
                    raise ValueError(f"TCGSelector {name!r}: two subtrees stand for action {label!r}")
                actions[label] = child
        self.external = actions is None
        if actions is not None:
            _check_actions(name, model, actions)
        super().__init__(name=name, memory=False,
                         children=None if actions is None else list(actions.values()),
                         behaviour_class_name=behaviour_class_name)
        self.model, self.clock, self.on_failure = model, clock, on_failure
        self.actions = None if actions is None else dict(actions)
        # not `self.policy`: py_trees' display reads a composite's .policy as a Parallel's
        self.policy_selector = PolicySelector(model, fallback=fallback, max_wait=max_wait,
                                              min_confidence=min_confidence, tolerance=tolerance,
                                              perception=perception)
        self.observations_key, self.action_key = observations_key, action_key
        self.bb = self.attach_blackboard_client(name=f"{name}/tcg")
        self.bb.register_key(observations_key, access=Access.WRITE)
        self._observations_abs = py_trees.blackboard.Blackboard.absolute_name(
            self.bb.namespace, observations_key)
        self.bb.register_key(action_key, access=Access.WRITE)
        self.guards: dict[str, Any] = {}
        self.session = 0
        self._queue: list[Any] = []
        self._reset()

    def configure(self, **policy_options: Any) -> None:
        """Change the policy's options (fallback, max_wait, min_confidence, tolerance,
        perception) between sessions, e.g. from ROS parameters; the tree is built first, then
        configured."""
        old = self.policy_selector
        options = {"fallback": old.fallback, "max_wait": old.max_wait,
                   "min_confidence": old.min_confidence, "tolerance": old.tol,
                   "perception": old.use_perception, **policy_options}
        self.policy_selector = PolicySelector(self.model, **options)

    def use_observations_key(self, key: str) -> None:
        """Take observations from the blackboard list `key` from now on (a tree built with the
        default key, given a key of its own: two selectors in one process never share one)."""
        self.bb.register_key(key, access=Access.WRITE)
        self.observations_key = key
        self._observations_abs = py_trees.blackboard.Blackboard.absolute_name(
            self.bb.namespace, key)

    def _reset(self) -> None:
        self.selected: str | None = None
        self.begun = self.done = False
        self.index = -1
        self.result: Status | None = None
        self.outcome: str | None = None
        self.history: list[ActionRecord] = []
        self.extra_counts = {"garbage": 0, "errors": 0}

    # --- py_trees life cycle ----------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        """Bind the guards of external mode, so a missing action fails before the first tick."""
        if self.external:
            self._bind_guards()

    def initialise(self) -> None:
        """Start a session: the TCG's start node is selected."""
        if self.external and not self.guards:
            self._bind_guards()
        self._reset()
        self.session = next(_SESSIONS)     # unique across selectors: watchers never mix sessions up
        self.bb.set(self.action_key, None)
        if not self.bb.exists(self.observations_key):
            self.bb.set(self.observations_key, [])
        d = self.policy_selector.start(self.clock.now())
        self._select(d)

    def tick(self):
        """Take observations, decide when the deadline passed, tick the selected subtree only."""
        if self.status != Status.RUNNING:
            self.current_child = None
            self.initialise()
        t = self.clock.now()
        self._take_observations()
        self._decide(t)
        for _ in range(2):     # at most one hand-over per tick: the next action starts at once
            if self.external or self.result is not None or self.done:
                break
            child = self.actions[self.selected]
            self._switch_to(child)
            if not self.begun:
                self.begin_action(self.selected)
            yield from child.tick()
            if child.status not in (Status.SUCCESS, Status.FAILURE):
                break      # still running: ticked once this tick
            self.end_action(self.selected, child.status, getattr(child, "ended_at", None))
            self._decide(t)
        if self.result is not None:
            self.stop(self.result)
        else:
            self.status = Status.RUNNING
        yield self

    def terminate(self, new_status: Status) -> None:
        """Interrupted from above: the session is abandoned; the subtrees are stopped by stop()."""
        if new_status == Status.INVALID and self.selected is not None and self.result is None:
            self.outcome = "interrupted"
            if self.history and self.history[-1].status == "running":
                self.history[-1].status = "stopped"
            self.bb.set(self.action_key, None)

    # --- what the subtrees (or guards) report -------------------------------------------------
    def begin_action(self, label: str) -> None:
        """The selected action's subtree ticks for the first time now: its real start."""
        if label != self.selected or self.begun:
            return
        t = self.clock.now()
        self.begun = True
        self.policy_selector.action_started(label, t)
        d = self.policy_selector.last_decision
        self.history.append(ActionRecord(label, t, None, d.probability if d else 1.0))
        self.bb.set(self.action_key, ActionInfo(label, t, t + self.model.nodes[label].duration,
                                                None, self.index, self.session))

    def end_action(self, label: str, status: Status, ended_at: float | None = None) -> None:
        """The selected action's subtree finished (SUCCESS or FAILURE): now, or at `ended_at`
        when the robot reported it more precisely than the tick (between its start and now)."""
        if label != self.selected or not self.begun or self.done:
            return
        t = self.clock.now()
        if isinstance(ended_at, (int, float)) and self.history[-1].start <= ended_at <= t:
            t = float(ended_at)
        failed = status == Status.FAILURE
        self.history[-1].end = t
        self.history[-1].status = "failure" if failed else "success"
        info = self.bb.get(self.action_key)
        if isinstance(info, ActionInfo) and info.label == label:
            self.bb.set(self.action_key, dataclasses.replace(info, end=t))
        if failed and self.on_failure == "fail":
            self.result, self.outcome = Status.FAILURE, "action_failed"
            return
        self.done = True
        self.policy_selector.action_ended(label, t)

    def observe(self, obs: Any) -> None:
        """Queue one observation for the next tick (the same path as the blackboard list)."""
        self._queue.append(obs)

    # --- internals ------------------------------------------------------------------------
    def _select(self, d: Decision) -> None:
        self.selected, self.begun, self.done = d.action, False, False
        self.index += 1

    def _decide(self, t: float) -> None:
        if self.result is not None or not self.done:
            return
        d = self.policy_selector.step(t)
        if d is None:
            return
        if d.action is None:
            self.outcome = self.policy_selector.outcome
            self.result = Status.SUCCESS if self.outcome == "success" else Status.FAILURE
            self.bb.set(self.action_key, None)
        else:
            self._select(d)

    def _switch_to(self, child: py_trees.behaviour.Behaviour) -> None:
        if self.current_child is not child:
            if self.current_child is not None and self.current_child.status != Status.INVALID:
                self.current_child.stop(Status.INVALID)
            self.current_child = child

    @property
    def feedback_message(self) -> str:
        """Computed when displayed, not on every tick: ticks stay as cheap as a plain Selector's."""
        if getattr(self, "policy_selector", None) is None or self.selected is None \
                and self.result is None:
            return ""
        return self._feedback(self.clock.now())

    @feedback_message.setter
    def feedback_message(self, _value: str) -> None:
        pass   # py_trees resets it; the property above is the source of truth

    def _take_observations(self) -> None:
        # The hot path reads the blackboard's storage directly (a dict look-up); the client
        # registered the key, and writes still go through it.
        items = py_trees.blackboard.Blackboard.storage.get(self._observations_abs, None)
        if not self._queue and type(items) is list and not items:
            return
        batch, self._queue = self._queue, []
        if isinstance(items, list):
            batch += items
            items.clear()
        elif items is None and not py_trees.blackboard.Blackboard.exists(self._observations_abs):
            self.bb.set(self.observations_key, [])
        else:
            self.extra_counts["garbage"] += 1
            self.bb.set(self.observations_key, [])
        for obs in batch:
            self._observe(obs)

    def _observe(self, obs: Any) -> None:
        try:
            if isinstance(obs, dict):
                obs = Observation(obs.get("label"), obs.get("start"), obs.get("end"),
                                  obs.get("confidence"), obs.get("id"))
            elif isinstance(obs, (tuple, list)) and 2 <= len(obs) <= 3:
                obs = Observation(*obs)
            self.policy_selector.observe(obs)
        except Exception:          # the policy counts the garbage it knows; this is the rest
            self.extra_counts["errors"] += 1
            self.policy_selector.counts["discarded"] += 1

    @property
    def counts(self) -> dict[str, int]:
        """Observations taken and discarded, by reason (the policy's counts plus blackboard garbage)."""
        return {**self.policy_selector.counts, **self.extra_counts}

    def _feedback(self, t: float) -> str:
        if self.result is not None:
            return f"session {self.outcome} after {len(self.history)} actions"
        d = self.policy_selector.last_decision
        last = f" | last {d.label} p={d.probability:.2f}" if d else ""
        if not self.done:
            state = "running" if self.begun else "selected"
            since = f" {t - self.history[-1].start:.1f}s" if self.begun else ""
            return f"{self.selected} {state}{since}{last}"
        deadline = self.policy_selector.deadline
        wait = f"deadline in {max(0.0, deadline - t):.1f}s" if deadline is not None else "waiting"
        return f"{self.selected} done, {wait}{last}"

    def _bind_guards(self) -> None:
        root = self
        while root.parent is not None:
            root = root.parent
        guards = [n for n in root.iterate() if isinstance(n, TCGGuard) and n.targets(self)]
        for g in guards:
            g.bind(self)
        self.guards = {g.action: g for g in guards}
        missing = sorted(set(self.model.actions) - set(self.guards))
        extra = sorted(set(self.guards) - set(self.model.actions))
        if missing or extra:
            raise ValueError(_mismatch(self.name, self.model, missing, extra, "TCGGuard"))


class TCGGuard(PortsMixin, py_trees.decorators.Decorator):
    """Runs its child only while the TCG has selected `action`; FAILURE when it is not selected.

    SUCCESS while its action is done and the TCG has not decided yet, so a
    Selector of guards does not fall through between actions. `selector` is
    the TCGSelector (external mode: built with actions=None), its name, or
    None for the only one in the tree.
    """

    INPUT_PORTS: dict = {}
    OUTPUT_PORTS: dict = {}

    def __init__(self, name: str = "", action: str = "", selector: Any = None,
                 child: py_trees.behaviour.Behaviour | None = None,
                 behaviour_class_name: str | None = None):
        if child is None:
            raise ValueError(f"TCGGuard {name or action!r} needs a child")
        action = action or name.rsplit(".", 1)[-1]
        super().__init__(name=name or f"guard {action}", child=child,
                         behaviour_class_name=behaviour_class_name)
        self.action, self.tcg_action = action, action
        self.selector: TCGSelector | None = None
        self._target = selector
        if isinstance(selector, TCGSelector):
            self.bind(selector)

    def targets(self, selector: "TCGSelector") -> bool:
        t = self._target
        return t is None or t is selector or (isinstance(t, str) and
                                              (selector.name == t or selector.name.endswith("." + t)))

    def bind(self, selector: "TCGSelector") -> None:
        self.selector = selector
        selector.guards[self.action] = self

    def tick(self):
        """Tick the child only while selected; report its start and end to the selector."""
        if self.status != Status.RUNNING:
            self.initialise()
        sel = self.selector
        mine = sel is not None and sel.status == Status.RUNNING and sel.selected == self.action \
            and sel.result is None
        if mine and not sel.done:
            sel.begin_action(self.action)
            yield from self.decorated.tick()
            new = self.decorated.status
            if new in (Status.SUCCESS, Status.FAILURE):
                sel.end_action(self.action, new, getattr(self.decorated, "ended_at", None))
        else:
            if self.decorated.status == Status.RUNNING:
                self.decorated.stop(Status.INVALID)
            new = Status.SUCCESS if mine else Status.FAILURE
        self.feedback_message = "selected" if mine else "not selected"
        if new != Status.RUNNING:
            self.stop(new)
        self.status = new
        yield self

    def update(self) -> Status:
        """Unused: `tick` decides (py_trees requires the method)."""
        return self.status


def status_line(selector: TCGSelector) -> str:
    """One line of temporal context: clock, current node, recent steps and their triggers."""
    c = selector.counts
    dropped = f" | discarded {c['discarded']}/{c['observations']}" if c["discarded"] else ""
    return (f"[TCG t={selector.clock.now():.1f}s] {selector.feedback_message or '-'}"
            f" | context: {selector.policy_selector.context_line() or '-'}{dropped}")


def _check_actions(name: str, model: TCGModel, actions: dict) -> None:
    for label, b in actions.items():
        if not isinstance(b, py_trees.behaviour.Behaviour):
            raise ValueError(f"TCGSelector {name!r}: the subtree for {label!r} is not a "
                             f"py_trees behaviour ({type(b).__name__})")
    if len({id(b) for b in actions.values()}) != len(actions):
        raise ValueError(f"TCGSelector {name!r}: one behaviour is given for two actions")
    missing = sorted(set(model.actions) - set(actions))
    extra = sorted(set(actions) - set(model.actions))
    if missing or extra:
        raise ValueError(_mismatch(name, model, missing, extra, "subtree"))


def _mismatch(name: str, model: TCGModel, missing: list, extra: list, what: str) -> str:
    parts = []
    if missing:
        parts.append(f"the model has action(s) {', '.join(missing)} with no {what}")
    if extra:
        parts.append(f"{what}(s) for {', '.join(extra)} which the model lacks")
    return f"TCGSelector {name!r}: {'; '.join(parts)} (model actions: {', '.join(model.actions)})"
