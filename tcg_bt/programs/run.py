"""`tcg-bt run`: tick a tree on the simulated clock with a simulated or scripted human.

TREE is a shipped task (``object_naming``, ``packaging``), a tree file (.py with
``build()``, .xml), or a model file (.yaml): any model runs in the generic tree (one
robot-action leaf per action). ``--human`` is ``random`` (a shipped task's simulated
human), ``none``, a file or folder of recorded demonstrations (their responses
replayed), or a script: the simulated human's own (``"incorrect, correct@overlap"``,
``"5, 0.4:12"``) for a shipped task, else turns with the model's own labels
(``LABEL@after|overlap|during``, ``silent``). This is a program, so it may use the
simulated humans of `sim_humans`; the library never does.
"""
from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import py_trees

from ..bt.actions import SimExecutor
from ..bt.loading import default_model
from ..bt.humans import RecordedHumans, ReplayHuman, Silent, SimHuman, human_for_model
from ..bt.loading import generic_tree, load_tree, task_of
from ..bt.loop import RunResult, find_selector, run
from ..bt.selector import status_line
from ..bt.trees import NAMES
from ..bt.xml_trees import MAX_HZ, MAX_SIM_SECONDS, MAX_TICKS
from ..clock import SimClock
from ..errors import InputError
from ..model import TCGModel, load
from ..protocols import Human
from ..tasks import TASKS, task_of_labels

MODEL_SUFFIXES = (".yaml", ".yml")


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


def simulated_human(task: str | None, spec: str) -> Human | None:
    """A shipped task's simulated human (`sim_humans.leaves.human_for`)."""
    from sim_humans.leaves import HUMANS, human_for
    if task not in HUMANS:
        raise InputError("cannot tell which simulated human this tree needs: name the task "
                         "(module TASK, or task= on the XML root) or use --human none",
                         field="--human")
    return human_for(task, spec)


def _has_simulated_human(task: str | None) -> bool:
    try:
        from sim_humans.leaves import HUMANS
    except ImportError:
        return False
    return task in HUMANS


def choose_human(spec: str | None, task: str | None, model: TCGModel, xml: bool,
                 generic: bool) -> Human | None:
    """What --human means for this tree and model (see the module docstring)."""
    simulated = _has_simulated_human(task)
    if spec is not None and not spec.strip():   # not the default human, silently
        raise InputError("empty: give random, none, a script or a file", field="--human")
    if spec is None:                    # an XML tree's own script= attributes, else random
        if xml:
            return None
        if not simulated:
            return Silent() if generic else None
        spec = "random"
    low = spec.strip().lower()
    if low == "none":
        return Silent() if xml or generic else None
    if spec.strip() and os.path.exists(spec):
        return human_for_model(spec, model)
    if not simulated:
        return human_for_model(spec, model)
    try:
        return simulated_human(task, spec)
    except ValueError:
        if generic:     # a shipped task's model, scripted with the model's own labels
            return human_for_model(spec, model)
        raise


def recorded_executor(human: Human | None, model: TCGModel) -> SimExecutor | None:
    """For recorded responses (``--human DEMOS``), a `SimExecutor` taking the recorded robot's
    durations, so `run` replays as `tcg-bt replay` does (`tcg_bt.replay.replay_one`): each
    action lasts as the recorded one at its position when the labels agree, else the model's
    mean, and the responses keep their offsets from the action they answered. None otherwise
    (the model's mean durations)."""
    if isinstance(human, (RecordedHumans, ReplayHuman)):
        return SimExecutor(human.durations(model))
    return None


def _import_simulated_leaves() -> None:
    """XML trees may name SimParticipant / SimInspector: importing sim_humans registers them."""
    try:
        import sim_humans.leaves  # noqa: F401
    except ImportError:         # an install without the simulated humans: XML trees without them
        pass


def run_command(args) -> int:
    """`tcg-bt run TREE|MODEL.yaml [--model M] [--human ...] [--seed S] [--ascii] [--json]`."""
    if args.model is not None and not args.model:
        raise InputError("an empty file name", field="--model")     # not "no --model"
    generic = Path(args.tree).suffix in MODEL_SUFFIXES
    if args.tree not in NAMES and args.tree not in TASKS and not Path(args.tree).exists():
        raise InputError(f"no such tree {args.tree!r}: give a .py or .xml file, a model .yaml, "
                         f"or one of {', '.join(TASKS)}", field="TREE")
    if generic:
        if args.model:
            raise InputError("give either a model as TREE (the generic tree) or --model, not both",
                             field="--model")
        model = load(args.tree)
        task = getattr(task_of_labels(model.actions), "name", None)
    else:
        task = task_of(args.tree)
        if args.model:
            model = load(args.model)
        elif task in NAMES or task in TASKS:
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
    if xml:
        _import_simulated_leaves()
    try:
        human = choose_human(args.human, task, model, xml, generic)
    except InputError:
        raise
    except (ValueError, KeyError) as exc:
        raise InputError(str(exc).strip("'\""), field="--human") from None
    clock = SimClock(0.0)
    # recorded responses: the robot acts as long as the recorded robot did (a replay)
    executor = recorded_executor(human, model)
    tree = generic_tree(model, clock, human=human, seed=args.seed, executor=executor) if generic \
        else load_tree(args.tree, model, clock, human=human, seed=args.seed, executor=executor)
    if getattr(args, "no_perception_model", False):
        find_selector(tree).configure(perception=False)
    if human is not None and not any(isinstance(n, SimHuman) for n in tree.iterate()):
        # a robot's tree of one's own (build(model, clock)): the human runs beside it
        tree = py_trees.composites.Parallel(
            "session", policy=py_trees.common.ParallelPolicy.SuccessOnOne(),
            children=[SimHuman("human", human=human, clock=clock, seed=args.seed), tree])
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
        try:
            result = run(tree, clock, hz=args.hz, max_time=args.max_time, on_change=show, model=model,
                         executor=executor)
        except ValueError as exc:      # the tree's layout, checked at setup
            raise InputError(str(exc), None if args.tree in NAMES else args.tree, field="TREE") from None
        if args.json:
            print(json.dumps({"tree": args.tree, "seed": args.seed, "hz": args.hz,
                              "human": args.human or "default", **result.to_dict()}, indent=2))
        else:
            print(format_actions(result))
        sys.stdout.flush()
    except BrokenPipeError:     # `tcg-bt run ... | head`: the reader has what it wanted
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0
