"""Testing your own tree in CI: tick it with a scripted human on the simulated clock.

    from tcg_bt.testing import run_scripted
    run = run_scripted(build_robot, model, "incorrect, silent, correct@overlap")
    assert run.actions == ["COMMAND", "PROMPT", "PROMPT", "REWARD"] and run.outcome == "success"

The robot's tree is given as `build(model, clock)` (a function returning the tree
with its TCGSelector), an XML file, or an already built behaviour (its leaves get the
clock and the model at setup). The human follows a script of turns with the model's
own labels (``LABEL@after|overlap|during``, ``silent``; see `tcg_bt.bt.ScriptedHuman`)
or is any `tcg_bt.protocols.Human`. Everything runs on a `SimClock`: a session takes
milliseconds and gives the same result every time, however loaded the machine is.
"""
from __future__ import annotations

import inspect
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Union

import py_trees

from .bt.humans import ScriptedHuman, SimHuman
from .bt.loop import RunResult, find_selector, run
from .bt.xml_trees import load_xml
from .clock import SimClock
from .model import TCGModel
from .protocols import Executor, Human

Robot = Union[Callable[..., py_trees.behaviour.Behaviour], py_trees.behaviour.Behaviour, str, Path]


@dataclass
class ScriptedRun:
    """The robot actions in order, how the session ended, and the whole `RunResult`."""

    actions: list[str]
    outcome: str
    result: RunResult

    @property
    def times(self) -> list[tuple[str, float, float | None]]:
        """(label, start, end) of every robot action."""
        return [(a.label, a.start, a.end) for a in self.result.actions]


def run_scripted(robot: Robot, model: TCGModel, script: str | Human = "", *, hz: float = 10.0,
                 max_time: float = 600.0, seed: int = 0, executor: Executor | None = None,
                 start: float = 0.0) -> ScriptedRun:
    """Tick `robot` with a scripted human beside it until the session ends (or `max_time`).

    The outcome is the selector's ("success", "failure", "action_failed", ...) or
    "cut" when `max_time` simulated seconds passed first.
    """
    if isinstance(model, (str, Path)):
        raise TypeError(f"run_scripted needs a TCGModel, not the path {str(model)!r}: "
                        f"load it first with tcg_bt.load_model(path)")
    clock = SimClock(start)
    if isinstance(robot, (str, Path)):
        tree = load_xml(robot, model, clock, executor=executor)
    elif isinstance(robot, py_trees.behaviour.Behaviour):
        tree = robot
        own = getattr(find_selector(tree), "clock", None)
        if isinstance(own, SimClock):
            clock = own          # a tree built with its own simulated clock keeps it
    else:
        params = inspect.signature(robot).parameters
        tree = robot(model, clock, executor=executor) if "executor" in params else robot(model, clock)
    human = script if not isinstance(script, str) else ScriptedHuman(script, model)
    root = py_trees.composites.Parallel(
        "session", policy=py_trees.common.ParallelPolicy.SuccessOnOne(),
        children=[SimHuman("human", human=human, clock=clock, seed=seed), tree])
    result = run(root, clock, hz=hz, max_time=max_time, model=model, executor=executor)
    return ScriptedRun(result.sequence, result.outcome if result.status != "cut" else "cut", result)


__all__ = ["ScriptedRun", "run_scripted"]
