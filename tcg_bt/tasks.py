"""The tasks' vocabulary, in one place: labels, transitions, what the robot says or does, timings.

Everything that knows about a task by name (the simulated operator and humans, the
experiments, the soak, the robot leaves' defaults, the command line, the shipped
trees) reads it from here. A task is one `Task` entry; a new one is added with one
call, from anywhere (``sim_humans`` adds its own simulated tasks the same way)::

    from tcg_bt.tasks import Task, register
    register(Task("handover", robot="robot", actions=("REACH", "GIVE"),
                  transitions=("GRASP",), durations={"REACH": (2.0, 0.1), "GIVE": (1.5, 0.1)}))

The mappings below (`TRANSITIONS`, `ROBOT_LABELS`, `DEFAULT_DURATIONS`, ...) are live
views of the registry, so a task registered later shows up in them too.
"""
from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Iterator


@dataclass(frozen=True)
class Task:
    """One task: the robot's actions, the human's transition labels, the robot's defaults.

    `durations` maps each robot action to the (mean, sd) in seconds the simulated
    operator draws from; `phrases` (NAO: label -> (phrase, gesture)) and `motions`
    (Sawyer: label -> motion name) are the robot leaves' defaults. `robot` names the
    leaf kind of the task's tree: "nao", "sawyer", or "robot" (a plain `RobotAction`).
    `answered`: robot actions the simulated human responds to; `placements`: actions
    that are alternatives at one decision (the experiments count them apart).
    """

    name: str
    actions: tuple[str, ...]
    transitions: tuple[str, ...]
    robot: str = "robot"
    durations: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    phrases: Mapping[str, tuple[str, str]] = field(default_factory=dict)
    motions: Mapping[str, str] = field(default_factory=dict)
    answered: tuple[str, ...] = ()
    placements: tuple[str, ...] = ()
    description: str = ""

    def __post_init__(self) -> None:
        if not self.name or not self.actions:
            raise ValueError("a task needs a name and at least one robot action")
        for what in ("durations", "phrases", "motions"):
            unknown = set(getattr(self, what)) - set(self.actions)
            if unknown:
                raise ValueError(f"task {self.name!r}: {what} for labels that are not its "
                                 f"actions: {sorted(unknown)}")
        clash = set(self.actions) & set(self.transitions)
        if clash:
            raise ValueError(f"task {self.name!r}: {sorted(clash)} both robot action and transition")


_REGISTRY: dict[str, Task] = {}


def register(task: Task, replace: bool = False) -> Task:
    """Add a task to the registry (a second task of the same name is an error unless `replace`)."""
    if task.name in _REGISTRY and not replace and _REGISTRY[task.name] != task:
        raise ValueError(f"task {task.name!r} is already registered")
    _REGISTRY[task.name] = task
    return task


def get(name: str) -> Task:
    """The registered task `name`; a `KeyError` naming the known ones otherwise."""
    try:
        return _REGISTRY[name]
    except KeyError:
        raise KeyError(f"unknown task {name!r}, expected one of {', '.join(_REGISTRY)}") from None


def names() -> tuple[str, ...]:
    """The registered tasks' names, in registration order."""
    return tuple(_REGISTRY)


def task_of_labels(actions: Sequence[str]) -> Task | None:
    """The registered task whose robot actions are exactly `actions` (a model's), if any."""
    wanted = set(actions)
    return next((t for t in _REGISTRY.values() if set(t.actions) == wanted), None)


class _Names(Sequence):
    """`TASKS`: the registered names as a live tuple-like sequence."""

    def __getitem__(self, i):
        return names()[i]

    def __len__(self) -> int:
        return len(_REGISTRY)

    def __repr__(self) -> str:
        return repr(names())


class _View(Mapping):
    """A live mapping over the registry: task name (or, `per_label`, action label) -> value."""

    def __init__(self, get_value: Callable[[Task], Any], per_label: bool = False):
        self._value, self._per_label = get_value, per_label

    def _items(self) -> dict:
        if not self._per_label:
            return {t.name: self._value(t) for t in _REGISTRY.values()}
        out: dict = {}
        for t in _REGISTRY.values():
            out.update(self._value(t))
        return out

    def __getitem__(self, key):
        return self._items()[key]

    def __iter__(self) -> Iterator:
        return iter(self._items())

    def __len__(self) -> int:
        return len(self._items())

    def __repr__(self) -> str:
        return repr(self._items())


OBJECT_NAMING = register(Task(
    "object_naming", robot="nao",
    actions=("COMMAND", "PROMPT", "REWARD", "ABORT"),
    transitions=("CORRECT", "INCORRECT"),
    durations=MappingProxyType({"COMMAND": (2.5, 0.2), "PROMPT": (3.0, 0.2),
                                "REWARD": (1.5, 0.1), "ABORT": (2.0, 0.1)}),
    phrases=MappingProxyType({
        "COMMAND": ("Can you show me the {object}?", "point_open_hand"),
        "PROMPT": ("Look, this is the {object}. Where is the {object}?", "point_at_object"),
        "REWARD": ("Great job!", "clap_hands"),
        "ABORT": ("That's okay, let's try again later.", "wave"),
    }),
    answered=("COMMAND", "PROMPT"),
    description="the NAO object-naming intervention (paper, section V-A)"))

PACKAGING = register(Task(
    "packaging", robot="sawyer",
    actions=("PICK", "P_DQA", "P_SQA", "P_BOX"),
    transitions=("INS",),
    durations=MappingProxyType({"PICK": (4.0, 0.2), "P_DQA": (3.0, 0.15),
                                "P_SQA": (2.5, 0.15), "P_BOX": (2.0, 0.1)}),
    motions=MappingProxyType({"PICK": "reach_pick_item", "P_DQA": "place_detailed_qa_area",
                              "P_SQA": "place_superficial_qa_area", "P_BOX": "place_in_box"}),
    answered=("P_DQA", "P_SQA"),
    placements=("P_DQA", "P_SQA", "P_BOX"),
    description="the Sawyer collaborative packaging task (paper, section V-B)"))

HANDOVER = register(Task(
    "handover", robot="robot",
    actions=("Offer_Item", "Retract_Arm", "Release_Grip", "Stow_Item", "say_Sorry"),
    transitions=("Reach_Out", "wave_Off"),
    durations=MappingProxyType({"Offer_Item": (3.0, 0.25), "Retract_Arm": (1.5, 0.1),
                                "Release_Grip": (1.0, 0.1), "Stow_Item": (2.0, 0.1),
                                "say_Sorry": (2.0, 0.15)}),
    answered=("Offer_Item",),
    description="a robot arm offers an item, the person takes it or waves it off (sim_humans.receiver)"))

TASKS = _Names()
TRANSITIONS = _View(lambda t: t.transitions)
ROBOT_LABELS = _View(lambda t: t.actions)
DEFAULT_DURATIONS = _View(lambda t: t.durations, per_label=True)
NAO_ACTIONS = _View(lambda t: t.phrases, per_label=True)
SAWYER_MOTIONS = _View(lambda t: t.motions, per_label=True)
PLACEMENTS = PACKAGING.placements
DEFAULT_DURATION = 1.0   # seconds, when neither a leaf, a model nor a task says

__all__ = ["DEFAULT_DURATION", "DEFAULT_DURATIONS", "HANDOVER", "NAO_ACTIONS", "OBJECT_NAMING",
           "PACKAGING", "PLACEMENTS", "ROBOT_LABELS", "SAWYER_MOTIONS", "TASKS", "TRANSITIONS", "Task",
           "get", "names", "register", "task_of_labels"]
