"""The tick loop: a py_trees `BehaviourTree` ticked on a simulated clock until the session ends.

`run` ticks at a fixed rate (default 10 Hz) on a `SimClock`, jumping the clock from
tick to tick, so a session takes milliseconds and gives the same result every time.
"Print on change" is py_trees' own `SnapshotVisitor`: `on_change(root)` is called
after each tick on which a ticked behaviour's status differs from the previous tick's
(or a behaviour is ticked that was not before).
Infrastructure reaches the behaviours as py_trees_ros hands it over: through
``setup(**kwargs)`` (``clock=``, ``model=``, ``executor=``), see `setup_tree`.
"""
from __future__ import annotations

import math

from dataclasses import dataclass, field
from typing import Any, Callable

import py_trees
from py_trees.common import Status

from ..clock import Clock, SimClock
from ..errors import InputError
from .humans import SimHuman
from .blackboard import ActionInfo
from .selector import TCGSelector


@dataclass
class RunResult:
    """What one run did: the robot's actions with times, the decisions, the human's responses."""

    status: str
    outcome: str | None
    actions: list[ActionInfo]
    decisions: list[Any]
    responses: list[Any] = field(default_factory=list)
    counts: dict[str, int] = field(default_factory=dict)
    ticks: int = 0
    start: float = 0.0
    end: float = 0.0

    @property
    def sequence(self) -> list[str]:
        return [a.label for a in self.actions]

    def to_dict(self) -> dict[str, Any]:
        return {"status": self.status, "outcome": self.outcome, "ticks": self.ticks,
                "start": self.start, "end": self.end,
                "actions": [a.to_dict() for a in self.actions],
                "decisions": [d.explain() for d in self.decisions],
                "responses": [{"label": r.label, "start": r.start, "end": r.end}
                              for r in self.responses],
                "counts": self.counts}


def find_selector(root: py_trees.behaviour.Behaviour) -> TCGSelector:
    """The tree's TCGSelector (the first one); an `InputError` when there is none."""
    for node in root.iterate():
        if isinstance(node, TCGSelector):
            return node
    raise InputError("the tree has no TCGSelector", field="TREE")


class BehaviourTree(py_trees.trees.BehaviourTree):
    """py_trees' BehaviourTree; a tick with no visitors and no handlers skips their loops
    (py_trees walks the whole tree once more per tick for "full" visitors), which keeps
    simulated sessions as fast as ticking the root by hand."""

    def tick(self, pre_tick_handler=None, post_tick_handler=None) -> None:
        if self.visitors or self.pre_tick_handlers or self.post_tick_handlers \
                or pre_tick_handler is not None or post_tick_handler is not None:
            return super().tick(pre_tick_handler, post_tick_handler)
        for _ in self.root.tick():
            pass
        self.count += 1


def setup_tree(root: py_trees.behaviour.Behaviour | py_trees.trees.BehaviourTree,
               clock: Clock | None = None, **infrastructure: Any) -> py_trees.trees.BehaviourTree:
    """A `BehaviourTree` of `root`, set up: every behaviour's ``setup(clock=, model=, ...)``.

    Leaves built without a clock or model take them here; the selector checks its
    layout (guards, human leaves) and raises a `ValueError` naming what is wrong.
    """
    tree = root if isinstance(root, py_trees.trees.BehaviourTree) else BehaviourTree(root)
    if clock is None:
        clock = next((n.clock for n in tree.root.iterate() if isinstance(n, TCGSelector)), None)
    kwargs = {k: v for k, v in {"clock": clock, **infrastructure}.items() if v is not None}
    tree.setup(**kwargs)
    return tree


def run(root: py_trees.behaviour.Behaviour, clock: SimClock, hz: float = 10.0,
        max_time: float = 600.0, on_change: Callable[[py_trees.behaviour.Behaviour], None] | None = None,
        setup: bool = True, **infrastructure: Any) -> RunResult:
    """Tick `root` every 1/hz s of simulated time until it is no longer RUNNING (or max_time).

    `on_change(root)` is called after each tick on which the tree's snapshot changed.
    With `setup`, the behaviours are set up first with ``clock=`` and `infrastructure`.
    """
    if not 0 < hz < math.inf:
        raise ValueError(f"hz must be a finite number > 0, got {hz}")
    if not 0 < max_time < math.inf:     # NaN or inf never cut a run whose tree never ends
        raise ValueError(f"max_time must be a finite number of seconds > 0, got {max_time}")
    selector = find_selector(root)
    tree = setup_tree(root, clock, **infrastructure) if setup else BehaviourTree(root)
    changes = py_trees.visitors.SnapshotVisitor()
    if on_change is not None:
        tree.add_visitor(changes)
    t0, ticks = clock.now(), 0
    while True:
        tree.tick()
        ticks += 1
        if on_change is not None and changes.changed:
            on_change(root)
        if root.status != Status.RUNNING:
            break
        if clock.now() - t0 >= max_time:
            root.stop(Status.INVALID)    # cut: stop the tree cleanly, nothing left running
            break
        clock.set(t0 + ticks / hz)
    # what the humans did, not what they would have done had the session gone on
    done = clock.now() + 1e-9
    responses = [r for n in root.iterate() if isinstance(n, SimHuman) for r in n.responses
                 if r.start <= done]
    return RunResult(root.status.value if root.status not in (Status.RUNNING, Status.INVALID) else "cut",
                     selector.outcome, list(selector.history),
                     list(selector.policy_selector.decisions),
                     sorted(responses, key=lambda r: (r.start, r.end)), selector.counts, ticks,
                     t0, clock.now())
