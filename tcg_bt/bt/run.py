"""Ticking a tree on a simulated clock: `run`, tree loading, closed-loop replay, `tcg-bt run`.

`run` ticks at a fixed rate (default 10 Hz) on a `SimClock`, jumping the clock
from tick to tick, so a session takes milliseconds and gives the same result
every time. `replay_tree` is the validation replay of `tcg_bt.replay.replay_one`
played closed-loop through a tree (recorded responses re-timed from each robot
action's real start, recorded durations), for the experiments' ``--tree`` mode.
"""
from __future__ import annotations

import functools
import importlib
import importlib.util
import inspect
import json
import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import py_trees
from py_trees.common import Status

from ..clock import SimClock
from ..errors import InputError
from ..model import TCGModel, load
from ..replay import ReplayResult, decision_accuracy, mismatch_reason
from .actions import RobotAction, SimExecutor
from .humans import ReplayHuman, SimHuman, Silent, inspector, participant, recorded_durations
from .selector import ActionRecord, TCGSelector, status_line
from .trees import NAMES
from ..files import check_regular
from .xml_trees import MAX_HZ, MAX_SIM_SECONDS, MAX_TICKS, call_tree_code, check_xml, load_xml

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class RunResult:
    """What one run did: the robot's actions with times, the decisions, the human's responses."""

    status: str
    outcome: str | None
    actions: list[ActionRecord]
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
    for node in root.iterate():
        if isinstance(node, TCGSelector):
            return node
    raise InputError("the tree has no TCGSelector", field="TREE")


def run(root: py_trees.behaviour.Behaviour, clock: SimClock, hz: float = 10.0,
        max_time: float = 600.0, on_change: Callable[[py_trees.behaviour.Behaviour], None] | None = None,
        setup: bool = True) -> RunResult:
    """Tick `root` every 1/hz s of simulated time until it is no longer RUNNING (or max_time).

    `on_change(root)` is called after each tick on which any node's status changed.
    """
    if not hz > 0:
        raise ValueError(f"hz must be > 0, got {hz}")
    selector = find_selector(root)
    if setup:
        root.setup_with_descendants()
    t0, ticks, previous = clock.now(), 0, None
    while True:
        root.tick_once()
        ticks += 1
        if on_change is not None:
            snapshot = tuple(n.status for n in root.iterate())
            if snapshot != previous:
                on_change(root)
            previous = snapshot
        if root.status != Status.RUNNING:
            break
        if clock.now() - t0 >= max_time:
            root.stop(Status.INVALID)    # cut: stop the tree cleanly, nothing left running
            break
        clock.set(t0 + ticks / hz)
    responses = [r for n in root.iterate() if isinstance(n, SimHuman) for r in n.responses]
    return RunResult(root.status.value if root.status not in (Status.RUNNING, Status.INVALID) else "cut",
                     selector.outcome, list(selector.history),
                     list(selector.policy_selector.decisions),
                     sorted(responses, key=lambda r: (r.start, r.end)), selector.counts, ticks,
                     t0, clock.now())


# --- trees and models by name ---------------------------------------------------------------
def task_of(tree: str) -> str | None:
    """The task a tree is for: a shipped name, a .py module's TASK, or an XML root's task=."""
    if tree in NAMES:
        return tree
    path = Path(tree)
    if path.suffix == ".xml" and path.exists():
        check_xml(path)
        try:
            task = ET.parse(path).getroot().attrib.get("task")
        except ET.ParseError as exc:
            raise InputError(f"not well-formed XML: {exc}", path=str(path)) from None
        return task or (path.stem if path.stem in NAMES else None)
    if path.suffix == ".py" and path.exists():
        return getattr(_module(path), "TASK", None) or (path.stem if path.stem in NAMES else None)
    return None


@functools.lru_cache(maxsize=None)
def _module(path: Path):
    check_regular(path, "tree")
    spec = importlib.util.spec_from_file_location(f"tcg_tree_{path.stem}", path)
    module = importlib.util.module_from_spec(spec)
    call_tree_code(path, spec.loader.exec_module, module)    # trusted code; its errors are exit 2
    if not callable(getattr(module, "build", None)):
        raise InputError("a tree module must define build(model, clock, human=None, ...)",
                         path=str(path))
    return module


def load_tree(tree: str, model: TCGModel, clock, human: Any = None, seed: int = 0,
              executor: Any = None) -> py_trees.behaviour.Behaviour:
    """Build a tree: a shipped name (``object_naming``, ``packaging``), a .py file or a .xml file.

    A .py tree without a human is the robot's tree alone; an XML tree keeps its
    human leaves, which get `human` when one is given (else their script= attribute).
    A tree that cannot be built (the selector's and the leaves' checks) is an `InputError`.
    """
    try:
        return _build_tree(tree, model, clock, human, seed, executor)
    except InputError:
        raise
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(str(exc), None if tree in NAMES else tree, field="TREE") from None


def _build_tree(tree: str, model: TCGModel, clock, human: Any, seed: int, executor: Any):
    if tree in NAMES:
        module = importlib.import_module(f"{__package__}.trees.{tree}")
        return module.build(model, clock, human=human, seed=seed, executor=executor)
    path = Path(tree)
    if not path.exists():
        raise InputError(f"no such tree: give a .py or .xml file or one of {', '.join(NAMES)}",
                         field="TREE")
    if path.suffix == ".xml":
        return load_xml(path, model, clock, human=human, seed=seed, executor=executor)
    if path.suffix == ".py":
        build = _module(path.resolve()).build
        params = inspect.signature(build).parameters
        kw = {k: v for k, v in (("human", human), ("seed", seed), ("executor", executor))
              if k in params or any(p.kind == p.VAR_KEYWORD for p in params.values())}
        root = call_tree_code(path, build, model, clock, **kw)
        if not isinstance(root, py_trees.behaviour.Behaviour):
            raise InputError(f"build() returned {type(root).__name__}, not a py_trees behaviour",
                             str(path), field="TREE")
        return root
    raise InputError(f"a tree is a .py or .xml file, got {path.suffix or 'no suffix'}", field="TREE")


@functools.lru_cache(maxsize=None)
def default_model(task: str) -> TCGModel:
    """The task's shipped model if there is one, else learned now from simulated demonstrations."""
    for folder in (Path(__file__).resolve().parents[1] / "data" / "models", ROOT / "models"):
        path = folder / f"{task}.yaml"
        if path.exists():
            return load(path)
    # an installed package without models/: learn them from the shipped training set
    from sim_humans.operator import TRANSITIONS
    from ..demonstrations import read_demonstrations
    from ..learning import learn
    train = Path(__file__).resolve().parents[1] / "data" / task / "train"
    return learn(*read_demonstrations([train], TRANSITIONS[task]))


def human_for(task: str | None, spec: str | None) -> Any:
    """--human: "random" (default), "none", or a script for the task's simulated human."""
    spec = "random" if spec is None else spec
    if spec.strip().lower() == "none":
        return None
    if task == "object_naming":
        return participant(spec)
    if task == "packaging":
        return inspector(spec)
    raise InputError("cannot tell which simulated human this tree needs: name the task "
                     "(module TASK, or task= on the XML root) or use --human none", field="--human")


# --- closed-loop replay through a tree ----------------------------------------------------------
def generic_tree(model: TCGModel, clock, human: Any = None, seed: int = 0, executor: Any = None):
    """Any model's tree: a RobotAction leaf per action, the human in parallel."""
    tcg = TCGSelector("tcg", model, {a: RobotAction(a, clock=clock, executor=executor, model=model)
                                     for a in model.actions}, clock)
    if human is None:
        return tcg
    return py_trees.composites.Parallel(
        "session", policy=py_trees.common.ParallelPolicy.SuccessOnOne(),
        children=[SimHuman("human", human=human, clock=clock, seed=seed), tcg])


def replay_tree(model: TCGModel, demo, hz: float = 100.0, build: Callable | None = None) -> ReplayResult:
    """`replay_one`, closed-loop through a behaviour tree ticked at `hz` on a SimClock.

    `build(model, clock, human=, seed=, executor=)` makes the tree (default `generic_tree`);
    a run is cut, like the replay, after twice the recording's length.
    """
    robot = demo.robot_actions
    clock = SimClock(robot[0].start)
    tree = (build or generic_tree)(model, clock, human=ReplayHuman(demo, model.tolerance), seed=0,
                                   executor=SimExecutor(recorded_durations(demo, model)))
    result = run(tree, clock, hz=hz, max_time=2 * max(demo.end - demo.start, 1.0))
    recorded, produced = [a.label for a in robot], result.sequence
    outcome = result.outcome or "cut"
    match = produced == recorded and outcome == "success"
    reason = "" if match else mismatch_reason(recorded, produced, outcome)
    n, correct = decision_accuracy(model, demo)
    return ReplayResult(demo.name, recorded, produced, match, outcome, reason, n, correct,
                        [d.order for d in result.decisions[1:]])


# --- tcg-bt run -------------------------------------------------------------------------------
def format_actions(result: RunResult) -> str:
    lines = ["robot actions:"]
    for a in result.actions:
        end = f"{a.end:7.2f}" if a.end is not None else "      -"
        lines.append(f"  {a.start:7.2f} {end}  {a.label:<8} p={a.probability:.2f}"
                     f"{'' if a.status == 'success' else '  [' + a.status + ']'}")
    if result.responses:
        lines.append("human responses:")
        lines += [f"  {r.start:7.2f} {r.end:7.2f}  {r.label}" for r in result.responses]
    c = result.counts
    lines.append(f"outcome: {result.outcome or 'cut'} ({result.status}) after {len(result.actions)} "
                 f"actions, {result.end - result.start:.1f} s simulated in {result.ticks} ticks; "
                 f"observations {c.get('observations', 0)}, discarded {c.get('discarded', 0)}")
    return "\n".join(lines)


def run_command(args) -> int:
    """`tcg-bt run TREE [--model M] [--human SCRIPT|random|none] [--seed S] [--ascii] [--json]`."""
    if args.tree not in NAMES and not Path(args.tree).exists():
        raise InputError(f"no such tree {args.tree!r}: give a .py or .xml file or one of "
                         f"{', '.join(NAMES)}", field="TREE")
    task = task_of(args.tree)
    if args.model:
        model = load(args.model)
    elif task in NAMES:
        model = default_model(task)
    else:
        raise InputError("give --model for a tree that is not one of the shipped tasks",
                         field="--model")
    if not 0 < args.hz <= MAX_HZ:
        raise InputError(f"--hz must be a positive number up to {MAX_HZ:g}, got {args.hz}", field="--hz")
    if not 0 < args.max_time <= MAX_SIM_SECONDS:
        raise InputError(f"--max-time must be a positive number up to {MAX_SIM_SECONDS:g}, "
                         f"got {args.max_time}", field="--max-time")
    if args.hz * args.max_time > MAX_TICKS:
        raise InputError(f"--hz x --max-time is more than {MAX_TICKS:,} ticks", field="--hz")
    xml = Path(args.tree).suffix == ".xml"
    try:
        if args.human is None:           # an XML tree's own script= attributes, else random
            human = None if xml else human_for(task, "random")
        elif args.human.strip().lower() == "none":
            human = Silent() if xml else None
        else:
            human = human_for(task, args.human)
    except InputError:
        raise
    except ValueError as exc:
        raise InputError(str(exc), field="--human") from None
    clock = SimClock(0.0)
    tree = load_tree(args.tree, model, clock, human=human, seed=args.seed)
    if getattr(args, "no_perception_model", False):
        find_selector(tree).configure(perception=False)
    show = None
    if not args.json and not args.quiet:
        draw = py_trees.display.ascii_tree if args.ascii else py_trees.display.unicode_tree
        selector = find_selector(tree)

        def show(root):
            print(f"--- t={clock.now():.1f}s ---")
            print(draw(root, show_status=True).rstrip("\n"))
            line = status_line(selector)
            print(line.replace("\u00b7", "-") if args.ascii else line)
            print()
    try:
        result = run(tree, clock, hz=args.hz, max_time=args.max_time, on_change=show)
        if args.json:
            print(json.dumps({"tree": args.tree, "seed": args.seed, "hz": args.hz,
                              "human": args.human or "default", **result.to_dict()}, indent=2))
        else:
            print(format_actions(result))
        sys.stdout.flush()
    except BrokenPipeError:     # `tcg-bt run ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
